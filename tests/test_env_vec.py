"""VecHevEnv: agreement with HevEnv, per-env autoreset on cycles of different lengths, summaries."""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.cycles.cycle import CycleError
from hev_sim.cycles.library import cycle_set, get_cycle
from hev_sim.envs.config import EnvConfig
from hev_sim.envs.hev_env import HevEnv
from hev_sim.envs.vec_env import VecHevEnv
from helpers.envs import FakePowertrain, short_cycle


def test_matches_independent_single_envs_on_real_model():
    ece, eudc = get_cycle("ECE15"), get_cycle("EUDC")
    per_env = [[ece], [eudc], [eudc, ece]]
    vec = VecHevEnv(3, per_env, seed=0)
    singles = [HevEnv(c, powertrain=vec.powertrain) for c in per_env]
    obs_v, _ = vec.reset(seed=0)
    obs_s = np.stack([e.reset(seed=0)[0] for e in singles])
    np.testing.assert_allclose(obs_v, obs_s, rtol=1e-6)
    rng = np.random.default_rng(42)
    for _ in range(150):
        act = rng.uniform(0, 1, 3)
        obs_v, r_v, _, trunc_v, info = vec.step(act)
        outs = [e.step(np.array([a], np.float32)) for e, a in zip(singles, act)]
        np.testing.assert_allclose(r_v, [o[1] for o in outs], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(info["soc"], [o[4]["soc"] for o in outs], rtol=1e-6)
        np.testing.assert_allclose(obs_v, np.stack([o[0] for o in outs]), rtol=1e-4, atol=1e-5)
        assert not trunc_v.any()


def test_autoreset_final_obs_and_summaries_with_different_lengths():
    a, b = short_cycle("a", 4), short_cycle("b", 7)
    pt = FakePowertrain()
    vec = VecHevEnv(2, [[a], [b]], powertrain=pt, seed=1)
    obs, _ = vec.reset()
    returns, ends, calls0 = np.zeros(2), {0: [], 1: []}, pt.calls
    for t in range(28):
        obs, r, term, trunc, info = vec.step(np.full(2, 0.3))
        returns += r
        assert not term.any()
        for ep in info["episodes"]:
            i = ep.env_index
            assert trunc[i] and ep.steps == (4, 7)[i] and ep.cycle == "ab"[i]
            assert ep.episode_return == pytest.approx(returns[i])
            # final_obs = (final SoC, trace end speed 0, zero accel); obs = new episode's first
            fin = vec.obs_norm.denormalise(info["final_obs"][i])
            np.testing.assert_allclose(fin, [ep.soc_final, 0.0, 0.0], atol=1e-6)
            new = vec.obs_norm.denormalise(obs[i])
            np.testing.assert_allclose(new, [0.6, (a, b)[i].speed_mps[0], (a, b)[i].accel_mps2[0]], atol=1e-6)
            ends[i].append(t)
            returns[i] = 0.0
        not_done = ~trunc
        np.testing.assert_array_equal(info["final_obs"][not_done], obs[not_done])
    assert ends == {0: [3, 7, 11, 15, 19, 23, 27], 1: [6, 13, 20, 27]}
    assert pt.calls - calls0 == 28                          # one powertrain call per step for all envs


def test_shared_set_spreads_envs_and_cycles_sequentially():
    src = cycle_set("source")
    vec = VecHevEnv(7, src, powertrain=FakePowertrain())
    _, info = vec.reset()
    names = [vec.cycle_names[i] for i in info["cycle_id"]]
    assert names == ["UDDS", "FTP75", "HWFET", "US06", "WLTC3b", "UDDS", "FTP75"]
    default = VecHevEnv(2, powertrain=FakePowertrain(), config=EnvConfig(cycles="target"))
    assert [default.cycle_names[i] for i in default.reset()[1]["cycle_id"]] == ["NEDC", "NEDC"]


def test_random_order_and_sampler_are_seeded():
    cycles = [short_cycle("a", 4), short_cycle("b", 6), short_cycle("c", 8)]

    def run(seed, **kw):
        vec = VecHevEnv(4, seed=seed, powertrain=FakePowertrain(), **kw)
        vec.reset(seed=seed)
        seen = []
        for _ in range(40):
            seen += [ep.cycle for ep in vec.step(np.full(4, 0.5))[4]["episodes"]]
        return seen

    cfg = EnvConfig(cycle_order="random")
    assert run(3, cycles_per_env=cycles, config=cfg) == run(3, cycles_per_env=cycles, config=cfg)
    assert len(set(run(3, cycles_per_env=cycles, config=cfg))) == 3
    sampler = lambda rng, i: cycles[int(rng.integers(3))]       # noqa: E731
    first, again = run(9, cycle_sampler=sampler), run(9, cycle_sampler=sampler)
    assert first == again and len(first) > 10


def test_bad_inputs_raise_clear_errors():
    c = short_cycle()
    with pytest.raises(ValueError, match="n_envs"):
        VecHevEnv(0, [c], powertrain=FakePowertrain())
    with pytest.raises(ValueError, match="per env"):
        VecHevEnv(3, [[c], [c]], powertrain=FakePowertrain())
    with pytest.raises(ValueError, match="not both"):
        VecHevEnv(2, [c], cycle_sampler=lambda r, i: c, powertrain=FakePowertrain())
    with pytest.raises(CycleError, match="dt_s"):
        VecHevEnv(1, [get_cycle("ECE15", dt_s=0.5)], powertrain=FakePowertrain())
    vec = VecHevEnv(2, [c], powertrain=FakePowertrain())
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros(2))
    vec.reset()
    with pytest.raises(ValueError, match="2 finite"):
        vec.step(np.zeros(3))


def test_same_seed_same_rollout_with_random_starts():
    cfg = EnvConfig(cycles="ECE15,EUDC", cycle_order="random", soc_init_spread=0.05)

    def rollout(seed):
        vec = VecHevEnv(3, config=cfg, seed=seed, powertrain=FakePowertrain())
        out = [vec.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        for _ in range(450):
            out.append(vec.step(rng.uniform(0, 1, 3))[0])
        return np.stack(out)

    a, b, c = rollout(4), rollout(4), rollout(5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
