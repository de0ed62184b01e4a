"""evaluate(): accounting through hev_sim.model.accounting, counters, vectorisation, CSV columns."""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.control.evaluate import EvalResult, evaluate, evaluate_many
from hev_sim.control.policy import ConstantPolicy, SequencePolicy
from hev_sim.cycles.cycle import cycle_from_samples
from hev_sim.cycles.library import get_cycle
from hev_sim.envs.reward import paper_reward
from hev_sim.model import accounting
from hev_sim.model.operating_point import Limit
from hev_sim.model.powertrain import Powertrain


@pytest.fixture(scope="module")
def pt():
    return Powertrain()


@pytest.fixture(scope="module")
def ece():
    """One ECE-15 urban segment-like trace: 120 s of the NEDC start."""
    full = get_cycle("NEDC")
    v = np.asarray(full.trace_speed_mps)[:121]
    return cycle_from_samples("NEDC120", np.arange(v.size), v)


def test_result_matches_a_hand_rollout_and_accounting(pt, ece):
    rng = np.random.default_rng(3)
    cmds = rng.uniform(0.0, 30e3, ece.n_steps) * (rng.random(ece.n_steps) < 0.5)
    res = evaluate(SequencePolicy(cmds), ece, pt, 0.6, name="seq")
    assert isinstance(res, EvalResult) and res.policy == "seq" and res.cycle == "NEDC120"
    soc, fuel, rew = 0.6, 0.0, []
    for k in range(ece.n_steps):
        r = pt.step(ece.speed_mps[k], ece.accel_mps2[k], cmds[k], soc, dt_s=ece.dt_s)
        rew.append(float(paper_reward(r.fuel_g, r.power_batt_w, r.soc_next, ece.dt_s,
                                      soc_start=soc)[0]))
        soc, fuel = float(r.soc_next), fuel + float(r.fuel_g)
    assert res.fuel_g == pytest.approx(fuel, rel=1e-9)
    assert res.soc_final == pytest.approx(soc, abs=1e-12)
    assert res.reward_sum == pytest.approx(sum(rew), rel=1e-9)
    assert res.reward_mean == pytest.approx(np.mean(rew), rel=1e-9)
    assert res.fuel_l_per_100km == pytest.approx(
        float(accounting.fuel_l_per_100km(fuel, ece.distance_m)), rel=1e-12)
    corr = accounting.soc_corrected_fuel_g(fuel, 0.6, soc, pt.params.battery)
    assert res.fuel_g_corrected == pytest.approx(float(corr), rel=1e-12)
    assert res.trajectory.soc.shape == (ece.n_steps + 1,)
    cols = res.trajectory.to_columns()
    assert set(cols) >= {"t_s", "soc_start", "soc_end", "power_eng_cmd_w", "fuel_g"}
    assert all(np.shape(c) == (ece.n_steps,) for c in cols.values())


def test_engine_starts_and_limit_time_are_counted(pt, ece):
    # Engine on in three separate blocks (while moving) → three starts.
    cmds = np.zeros(ece.n_steps)
    moving = np.flatnonzero(ece.speed_mps > 3.0)
    blocks = np.array_split(moving, 6)
    for b in blocks[::2]:
        cmds[b] = 15e3
    res = evaluate(SequencePolicy(cmds), ece, pt, 0.6)
    on = res.trajectory.eng_on.astype(bool)
    expected = int(np.count_nonzero(on & ~np.concatenate(([False], on[:-1]))))
    assert res.engine_starts == expected and expected >= 3
    for name, t in res.time_at_limit_s.items():
        bit = int(Limit[name])
        assert t == pytest.approx(np.count_nonzero(res.trajectory.limit_flags & bit) * ece.dt_s)
    assert set(res.summary()) >= {"fuel_l_per_100km_corrected", "delta_soc", "engine_starts"}


def test_engine_off_uses_no_fuel_and_drains_the_battery(pt, ece):
    res = evaluate(ConstantPolicy(0.0), ece, pt, 0.6)
    assert res.fuel_g == 0.0 and res.engine_starts == 0
    assert res.soc_final < 0.6
    assert res.fuel_g_corrected > 0.0  # the SoC deficit is charged as fuel


def test_vectorised_soc0_equals_separate_runs(pt, ece):
    pol = SequencePolicy(np.full(ece.n_steps, 8e3))
    many = evaluate(pol, ece, pt, np.array([0.5, 0.65]))
    for soc0, r in zip((0.5, 0.65), many):
        single = evaluate(pol, ece, pt, soc0)
        assert r.fuel_g == pytest.approx(single.fuel_g, rel=1e-12)
        np.testing.assert_allclose(r.trajectory.soc, single.trajectory.soc, atol=1e-12)


def test_evaluate_many_runs_cycles_of_different_lengths(pt, ece):
    short = cycle_from_samples("short", np.arange(61), np.asarray(ece.trace_speed_mps)[:61])
    pol = ConstantPolicy(10e3)
    both = evaluate_many(pol, [ece, short], pt, 0.6)
    assert [r.cycle for r in both] == ["NEDC120", "short"]
    assert both[1].trajectory.soc.shape == (61,)
    for c, r in zip((ece, short), both):
        assert r.fuel_g == pytest.approx(evaluate(pol, c, pt, 0.6).fuel_g, rel=1e-12)


def test_bad_soc0_is_rejected(pt, ece):
    with pytest.raises(ValueError, match="soc0"):
        evaluate(ConstantPolicy(), ece, pt, 1.5)
