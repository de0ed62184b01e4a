"""Baselines on the real powertrain: DP optimality vs ECMS/rule, exact replay, terminal SoC, cache."""
from __future__ import annotations

import numpy as np
import pytest

from hev_sim.control.baselines.dp.cache import cache_key, solve_cached

from hev_sim.control.baselines.dp.solver import DPConfig, solve
from hev_sim.control.baselines.ecms import EcmsConfig, EcmsPolicy
from hev_sim.control.baselines.rule import RuleBasedPolicy, RuleConfig
from hev_sim.control.evaluate import evaluate
from hev_sim.cycles.cycle import cycle_from_samples
from hev_sim.cycles.library import get_cycle
from hev_sim.model.powertrain import Powertrain

SOC0 = 0.6
COARSE = DPConfig(soc_step=0.002, power_step_w=2000.0, terminal_tol=0.004)
"""A coarser grid than the default, to keep the tests fast (the default is benchmarked)."""


@pytest.fixture(scope="module")
def pt():
    return Powertrain()


@pytest.fixture(scope="module")
def short_cycle():
    """The first 400 s of UDDS: urban stop-and-go with a 90 km/h-class hill."""
    full = get_cycle("UDDS")
    v = np.asarray(full.trace_speed_mps)[:401]
    return cycle_from_samples("UDDS400", np.arange(v.size) * full.dt_s, v, dt_s=full.dt_s)


@pytest.fixture(scope="module")
def dp_solution(pt, short_cycle):
    return solve(short_cycle, pt, SOC0, COARSE)


@pytest.fixture(scope="module")
def results(pt, short_cycle, dp_solution):
    return {
        "DP": evaluate(dp_solution.policy(), short_cycle, pt, SOC0, name="DP"),
        "ECMS": evaluate(EcmsPolicy(pt), short_cycle, pt, SOC0, name="ECMS"),
        "rule": evaluate(RuleBasedPolicy(pt), short_cycle, pt, SOC0, name="rule"),
    }


def test_dp_is_feasible_and_meets_terminal_soc(dp_solution):
    assert dp_solution.feasible
    assert abs(dp_solution.soc[-1] - SOC0) <= COARSE.terminal_tol + 1e-12
    assert np.isfinite(dp_solution.cost_to_go0)
    # The backward value and the forward path agree up to interpolation error.
    assert dp_solution.cost == pytest.approx(dp_solution.cost_to_go0, rel=0.03)


def test_dp_replay_reproduces_the_dp_trajectory_step_by_step(pt, short_cycle, dp_solution, results):
    r = results["DP"]
    np.testing.assert_allclose(r.trajectory.soc, dp_solution.soc, atol=1e-9)
    assert r.fuel_g == pytest.approx(dp_solution.fuel_g, rel=1e-9)
    assert r.unmet_traction_j == pytest.approx(0.0, abs=1e-6)
    assert abs(r.soc_final - SOC0) <= COARSE.terminal_tol + 1e-9
    # The replayed SoC stays inside the battery's enforced window at every step.
    batt = pt.params.battery
    assert r.trajectory.soc.min() >= batt.soc_min - 1e-9
    assert r.trajectory.soc.max() <= batt.soc_max + 1e-9


def test_dp_never_worse_than_ecms_or_rule(pt, short_cycle, results):
    # On the SoC-corrected fuel of the charge-sustaining runs ...
    for name in ("ECMS", "rule"):
        assert results["DP"].fuel_g_corrected <= results[name].fuel_g_corrected, name
    # ... and like for like: DP steered to the other policy's final SoC burns no more fuel
    # (its own small terminal miss, ≤ terminal_tol, is corrected through hev_sim.model.accounting).
    from hev_sim.model import accounting
    for name in ("ECMS", "rule"):
        other = results[name]
        sol = solve(short_cycle, pt, SOC0, COARSE, soc_end=other.soc_final)
        assert sol.feasible and sol.soc_end == other.soc_final
        fuel = accounting.soc_corrected_fuel_g(sol.fuel_g, other.soc_final, sol.soc[-1],
                                               pt.params.battery)
        assert fuel <= other.fuel_g, name


def test_ecms_and_rule_are_charge_sustaining_on_the_short_cycle(results):
    for name in ("ECMS", "rule"):
        assert abs(results[name].delta_soc) <= 0.02, name
        assert results[name].unmet_traction_j == pytest.approx(0.0, abs=1.0), name


def test_dp_is_deterministic(pt, short_cycle, dp_solution):
    again = solve(short_cycle, pt, SOC0, COARSE)
    np.testing.assert_array_equal(again.commands_w, dp_solution.commands_w)


def test_dp_reward_cost_beats_fuel_cost_on_reward(pt, short_cycle, dp_solution):
    """On the paper text's reward, which ranks the fuel optimum far below its own (on the
    aligned basis the two coincide up to the grid's error: test_reward_ceiling)."""
    from hev_sim.envs.reward import RewardConfig
    project = RewardConfig(basis="project")
    cfg = DPConfig(soc_step=0.004, power_step_w=4000.0, terminal_tol=0.008, cost="reward")
    sol = solve(short_cycle, pt, SOC0, cfg, reward_config=project)
    fuel_cfg = DPConfig(soc_step=0.004, power_step_w=4000.0, terminal_tol=0.008)
    sol_fuel = solve(short_cycle, pt, SOC0, fuel_cfg)
    r_rew = evaluate(sol.policy(), short_cycle, pt, SOC0, reward_config=project)
    r_fuel = evaluate(sol_fuel.policy(), short_cycle, pt, SOC0, reward_config=project)
    assert sol.feasible
    assert r_rew.reward_sum >= r_fuel.reward_sum - 1e-6
    assert r_rew.reward_sum == pytest.approx(-sol.cost, rel=1e-9)


def test_solve_cached_round_trips_and_keys_on_config(tmp_path, pt, short_cycle):
    cfg = DPConfig(soc_step=0.005, power_step_w=4000.0, terminal_tol=0.01)
    first = solve_cached(short_cycle, pt, SOC0, cfg, cache_dir=tmp_path)
    files = sorted(p.suffix for p in tmp_path.iterdir())
    assert files == [".json", ".npz"]
    second = solve_cached(short_cycle, pt, SOC0, cfg, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.commands_w, second.commands_w)
    assert second.config == cfg and second.fuel_g == first.fuel_g
    other = DPConfig(soc_step=0.005, power_step_w=4000.0, terminal_tol=0.02)
    assert cache_key(short_cycle, pt, SOC0, cfg) != cache_key(short_cycle, pt, SOC0, other)
    assert cache_key(short_cycle, pt, SOC0, cfg) != cache_key(short_cycle, pt, 0.55, cfg)
    # A damaged or foreign entry is ignored and rewritten, never half-read.
    (meta,) = tmp_path.glob("*.json")
    meta.write_text('{"cycle_name": "x"}')
    third = solve_cached(short_cycle, pt, SOC0, cfg, cache_dir=tmp_path)
    np.testing.assert_array_equal(third.commands_w, first.commands_w)
    assert '"soc_end"' in meta.read_text()


def test_rule_policy_thresholds(pt):
    pol = RuleBasedPolicy(pt, RuleConfig())
    from hev_sim.control.policy import PolicyInput
    mk = lambda v, a, soc: PolicyInput(step=np.zeros(3, int), t_s=np.zeros(3),  # noqa: E731
                                       speed_mps=np.asarray(v, float), accel_mps2=np.asarray(a, float),
                                       soc=np.asarray(soc, float))
    pol.reset()
    cmd = pol.act(mk([0.0, 5.0, 25.0], [0.0, 0.1, 0.0], [0.6, 0.6, 0.6]))
    assert cmd[0] == 0.0 and cmd[1] == 0.0          # standstill, light load: engine off
    assert cmd[2] >= RuleConfig().power_min_on_w    # above the EV speed limit: engine on
    with pytest.raises(ValueError, match="power_off_w"):
        RuleBasedPolicy(pt, RuleConfig(power_on_w=1e3, power_off_w=5e3))


def test_ecms_equivalence_factor_rises_when_soc_falls(pt):
    pol = EcmsPolicy(pt, EcmsConfig(ki=0.0))
    s_hi = pol.equivalence_factor(np.array([0.6]))  # latches the target at 0.6
    s_lo = pol.equivalence_factor(np.array([0.55]))
    assert s_hi[0] == pytest.approx(EcmsConfig().s0)
    assert s_lo[0] > s_hi[0]
