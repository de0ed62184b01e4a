"""The DP's fast (drivetrain-once) stage model equals the plain broadcast Powertrain.step."""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.control.baselines.dp.grid import power_grid, soc_grid

from hev_sim.control.baselines.dp.solver import DPConfig
from hev_sim.control.baselines.dp.stages import PowertrainStages, soc_window
from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain


@pytest.fixture(scope="module")
def pt():
    return Powertrain()


@pytest.mark.parametrize("projected", [False, True])
def test_split_stage_equals_full_step_everywhere(pt, projected):
    cycle = get_cycle("US06")  # hard accelerations and high speed: battery and MG limits bite
    grid_p = power_grid(pt.params.engine.power_max_w, 2000.0)
    lo, hi = soc_window(pt, DPConfig())
    soc = soc_grid(lo, hi, 0.01)
    fast = PowertrainStages(cycle, pt, grid_p, fast=True, projected=projected)
    slow = PowertrainStages(cycle, pt, grid_p, fast=False, projected=projected)
    rng = np.random.default_rng(0)
    steps = np.concatenate([rng.choice(cycle.n_steps, 40, replace=False),
                            [int(np.argmax(cycle.accel_mps2)), int(np.argmin(cycle.accel_mps2))]])
    n_adm = n_all = 0
    for k in steps:
        a, b = fast.outcomes(int(k), soc), slow.outcomes(int(k), soc)
        np.testing.assert_array_equal(a["admissible"], b["admissible"], err_msg=f"step {k}")
        ok = a["admissible"]
        assert ok.any(axis=0).all(), "every SoC column keeps at least one command"
        for name in ("fuel_g", "soc_next", "power_batt_w", "power_unmet_w"):
            np.testing.assert_allclose(a[name][ok], b[name][ok], rtol=1e-9, atol=1e-9,
                                       err_msg=f"{name} at step {k}")
        n_adm += int(ok.sum())
        n_all += ok.size
        np.testing.assert_array_equal(fast.commands(int(k)), slow.commands(int(k)))
    assert fast.fast and not slow.fast
    if projected:
        assert n_adm == n_all


def test_reward_cost_is_the_negated_paper_reward(pt):
    from hev_sim.envs.reward import paper_reward
    cycle = get_cycle("NEDC")
    grid_p = power_grid(pt.params.engine.power_max_w, 4000.0)
    model = PowertrainStages(cycle, pt, grid_p, cost="reward", unmet_penalty_g_per_j=0.0)
    soc = np.array([0.45, 0.6, 0.75])
    k = 300
    cost, soc_next, fuel = model.stage(k, soc)
    r = model.outcomes(k, soc)
    expected = -paper_reward(r["fuel_g"], r["power_batt_w"], r["soc_next"], cycle.dt_s,
                             soc_start=soc[None, :])[0]
    ok = r["admissible"]
    np.testing.assert_allclose(cost[ok], expected[ok])
    assert np.isinf(cost[~ok]).all()
    with pytest.raises(ValueError, match="cost"):
        PowertrainStages(cycle, pt, grid_p, cost="money")


def test_charge_neutral_command_zeroes_the_bus_power(pt):
    cycle = get_cycle("HWFET")
    grid_p = power_grid(pt.params.engine.power_max_w, 1000.0)
    model = PowertrainStages(cycle, pt, grid_p)
    added = 0
    for k in range(100, 700, 50):
        cmds = model.commands(k)
        assert cmds.size in (grid_p.size, grid_p.size + 1)
        np.testing.assert_array_equal(cmds[: grid_p.size], grid_p)
        if cmds.size > grid_p.size:
            added += 1
            bus = pt.electrical_demand(cycle.speed_mps[k], cycle.accel_mps2[k], cmds[-1:])
            assert abs(float(bus.power_bus_w[0])) < 50.0
    assert added >= 6   # cruising: the engine alone can carry the load at most steps
    plain = PowertrainStages(cycle, pt, grid_p, charge_neutral=False)
    np.testing.assert_array_equal(plain.commands(300), grid_p)
