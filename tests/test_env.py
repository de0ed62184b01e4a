"""HevEnv: gymnasium compliance on the real Prius model, and exact mechanics on a stand-in model."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hev_sim.cycles.library import cycle_set, get_cycle
from hev_sim.envs.config import EnvConfig, ObsNorm
from hev_sim.envs.hev_env import ENV_ID, HevEnv
from hev_sim.envs.action import ActionConfig
from hev_sim.envs.reward import RewardConfig, paper_reward
from hev_sim.model.accounting import fuel_l_per_100km, soc_corrected_fuel_g
from helpers.envs import FakePowertrain, short_cycle


def test_check_env_real_model():
    env = HevEnv("UDDS")
    check_env(env, skip_render_check=True)
    made = gym.make(ENV_ID, cycles="ECE15")
    obs, _ = made.reset(seed=1)
    assert made.observation_space.contains(obs)


def test_real_model_episode_is_consistent_with_accounting():
    env = HevEnv("ECE15")
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    fuel, rewards, steps = 0.0, 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(rng.uniform(0, 1, 1).astype(np.float32))
        assert env.observation_space.contains(obs)
        assert 0.0 <= info["action_applied"] <= 1.0 + 1e-9
        fuel, rewards, steps = fuel + info["fuel_g"], rewards + r, steps + 1
        if term or trunc:
            break
    assert trunc and not term and steps == get_cycle("ECE15").n_steps
    ep = info["episode"]
    assert ep.fuel_g == pytest.approx(fuel) and ep.episode_return == pytest.approx(rewards)
    battery = env.powertrain.params.battery
    expect = fuel_l_per_100km(soc_corrected_fuel_g(fuel, 0.6, info["soc"], battery), ep.distance_m)
    assert ep.fuel_l_per_100km_corrected == pytest.approx(float(expect))
    assert ep.soc_final == pytest.approx(info["soc"])


def test_observation_is_normalised_state_of_the_next_step():
    cyc = short_cycle()
    norm = ObsNorm(mean=(0.5, 1.0, 0.0), scale=(0.25, 2.0, 0.5))
    env = HevEnv(cyc, powertrain=FakePowertrain(), obs_norm=norm)
    obs, _ = env.reset(options={"soc": 0.7})
    np.testing.assert_allclose(obs, [(0.7 - 0.5) / 0.25, (cyc.speed_mps[0] - 1) / 2, cyc.accel_mps2[0] / 0.5],
                               rtol=1e-6)
    obs, r, *_, info = env.step(np.array([0.5], np.float32))
    np.testing.assert_allclose(norm.denormalise(obs), [info["soc"], cyc.speed_mps[1], cyc.accel_mps2[1]],
                               rtol=1e-6, atol=1e-7)


def test_reward_action_applied_and_clipping():
    pt = FakePowertrain()
    env = HevEnv(short_cycle(), powertrain=pt, config=EnvConfig(reward=RewardConfig(beta=100.0),
                                                                action=ActionConfig("linear")))
    env.reset(seed=3)
    _, r, _, _, info = env.step(np.array([1.7], np.float32))      # clipped to 1, engine caps at 0.8
    assert info["action_applied"] == pytest.approx(FakePowertrain.ENGINE_CAP)
    expect, elec = paper_reward(info["fuel_g"], info["power_batt_w"], info["soc"], 1.0,
                                RewardConfig(beta=100.0), soc_start=0.6)
    assert r == pytest.approx(float(expect)) and info["elec_equiv_g"] == pytest.approx(float(elec))
    _, _, _, _, info = env.step(np.array([-0.2], np.float32))
    assert info["action_applied"] == 0.0 and info["fuel_g"] == 0.0
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], np.float32))


def test_episode_end_truncate_or_terminate_and_step_after_end():
    cyc = short_cycle(n=4)
    for mode in ("truncate", "terminate"):
        env = HevEnv(cyc, powertrain=FakePowertrain(), config=EnvConfig(end_of_cycle=mode))
        env.reset()
        flags = [env.step(np.array([0.2], np.float32))[2:4] for _ in range(cyc.n_steps)]
        assert all(f == (False, False) for f in flags[:-1])
        assert flags[-1] == ((False, True) if mode == "truncate" else (True, False))
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.array([0.2], np.float32))


def test_cycle_order_seeding_and_options():
    a, b = short_cycle("a", 4), short_cycle("b", 6)
    env = HevEnv([a, b], powertrain=FakePowertrain())
    names = [env.reset(seed=0 if i == 0 else None)[1]["cycle"] for i in range(3)]
    assert names == ["a", "b", "a"]
    assert env.reset(seed=5)[1]["cycle"] == "a"                    # a seed restarts the sequence
    assert env.reset(options={"cycle": "B"})[1]["cycle"] == "b"
    with pytest.raises(Exception, match="not one of"):
        env.reset(options={"cycle": "c"})
    rnd = HevEnv([a, b], powertrain=FakePowertrain(),
                 config=EnvConfig(cycle_order="random", soc_init_spread=0.1))
    draws = [rnd.reset(seed=11)[1] for _ in range(2)]
    assert draws[0] == draws[1]                                   # same seed, same start
    socs = {round(rnd.reset()[1]["soc"], 6) for _ in range(20)}
    assert len(socs) > 10 and all(0.5 <= s <= 0.7 for s in socs)


def test_obs_norm_from_cycles_roundtrip_and_errors():
    cycles = [get_cycle("UDDS"), get_cycle("HWFET")]
    norm = ObsNorm.from_cycles(cycles)
    v = np.concatenate([c.speed_mps for c in cycles])
    assert norm.mean[1] == pytest.approx(v.mean()) and norm.scale[1] == pytest.approx(v.std())
    assert ObsNorm.from_dict(norm.to_dict()) == norm
    x = norm.normalise([0.6, 0.5], [3.0, 4.0], [0.1, -0.1])
    assert x.shape == (2, 3) and x.dtype == np.float32
    np.testing.assert_allclose(norm.denormalise(x), [[0.6, 3.0, 0.1], [0.5, 4.0, -0.1]], rtol=1e-6)
    assert ObsNorm.default() == ObsNorm.from_cycles(list(cycle_set("source")))
    with pytest.raises(ValueError, match="scale"):
        ObsNorm(mean=(0, 0, 0), scale=(1, 0, 1))


def test_config_errors_name_the_field():
    from hev_sim.configtools import ConfigError, from_dict
    with pytest.raises(ConfigError, match="cycle_order"):
        EnvConfig(cycle_order="shuffled")
    with pytest.raises(ConfigError, match="soc_init"):
        from_dict(EnvConfig, {"soc_init": 1.5})
    cfg = from_dict(EnvConfig, {"reward.beta": 10, "cycles": "source"})
    assert cfg.reward.beta == 10 and [c.name for c in cfg.resolve_cycles()][0] == "UDDS"
    with pytest.raises(ValueError, match="render_mode"):
        HevEnv("ECE15", powertrain=FakePowertrain(), render_mode="human")


def test_real_model_projection_shows_in_action_applied():
    """Near the top of the SoC window a full engine command cannot be absorbed: it is projected."""
    env = HevEnv("UDDS")
    env.reset(options={"soc": 0.79})
    applied = [env.step(np.array([1.0], np.float32))[4]["action_applied"] for _ in range(30)]
    assert max(applied) < 0.9 and min(applied) >= 0.0
    assert env.step(np.array([1.0], np.float32))[4]["limit_flags"] != 0


def test_other_step_length():
    env = HevEnv("ECE15", config=EnvConfig(dt_s=0.5), powertrain=FakePowertrain())
    env.reset(seed=0)
    steps = 0
    while not any(env.step(np.array([0.1], np.float32))[2:4]):
        steps += 1
    assert steps + 1 == 390
