"""DP algorithm on a toy stage model: exact against brute force, terminal constraint, policies."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from hev_sim.control.baselines.dp.grid import interp_uniform, power_grid, soc_grid

from hev_sim.control.baselines.dp.solver import DPConfig, DPReplayPolicy, solve_model
from hev_sim.control.policy import ConstantPolicy, Policy, PolicyInput, SequencePolicy


class ToyStages:
    """Battery-only toy: SoC moves by (demand − engine power)·k, fuel convex in power + start cost.

    With soc_per_w a multiple of the grid step / power step, every transition lands on a node so
    linear interpolation is exact and DP must equal exhaustive search.
    """

    def __init__(self, demand_w, power_grid_w, soc_per_w, idle_g=0.3, g_per_w=1e-4, quad=2e-9):
        self.demand_w = np.asarray(demand_w, float)
        self.n_steps = self.demand_w.size
        self.power_grid_w = np.asarray(power_grid_w, float)
        self.soc_per_w, self.idle_g, self.g_per_w, self.quad = soc_per_w, idle_g, g_per_w, quad

    def commands(self, k):
        return self.power_grid_w

    def fuel(self, p):
        return np.where(p > 0, self.idle_g + self.g_per_w * p + self.quad * p * p, 0.0)

    def stage(self, k, soc):
        p = self.power_grid_w[:, None]
        soc_next = soc[None, :] - (self.demand_w[k] - p) * self.soc_per_w
        fuel = np.broadcast_to(self.fuel(p), soc_next.shape).copy()
        return fuel, soc_next, fuel


def _brute_force(model, soc0, grid, tol):
    best = np.inf
    for seq in itertools.product(range(model.power_grid_w.size), repeat=model.n_steps):
        soc, fuel = soc0, 0.0
        for k, j in enumerate(seq):
            c, s, _ = model.stage(k, np.array([soc]))
            soc, fuel = s[j, 0], fuel + c[j, 0]
            if soc < grid[0] - 1e-9 or soc > grid[-1] + 1e-9:
                fuel = np.inf
                break
        if abs(soc - soc0) <= tol + 1e-9:
            best = min(best, fuel)
    return best


def test_dp_equals_brute_force_on_grid_aligned_toy():
    powers = np.array([0.0, 1000.0, 2000.0, 3000.0])
    model = ToyStages([1500.0, 500.0, 2500.0, 0.0, 1500.0], powers, soc_per_w=0.01 / 500.0)
    grid = soc_grid(0.5, 0.7, 0.01)
    cfg = DPConfig(soc_step=0.01, terminal_tol=0.0)
    sol = solve_model(model, grid, 0.6, cfg, cycle_name="toy")
    assert sol.feasible
    assert sol.fuel_g == pytest.approx(_brute_force(model, 0.6, grid, 0.0), rel=1e-9)
    assert sol.cost_to_go0 == pytest.approx(sol.cost, rel=1e-9)
    assert sol.soc[-1] == pytest.approx(0.6, abs=1e-12)


def test_dp_respects_terminal_tolerance_and_reports_infeasible():
    powers = np.array([0.0, 1000.0])
    # Demand far above what the engine grid can cover: SoC must fall, terminal SoC unreachable.
    model = ToyStages([5000.0] * 3, powers, soc_per_w=0.01 / 1000.0)
    grid = soc_grid(0.3, 0.8, 0.01)
    sol = solve_model(model, grid, 0.6, DPConfig(soc_step=0.01, terminal_tol=0.01))
    assert not sol.feasible
    assert sol.cost_to_go0 > DPConfig().terminal_penalty_g_per_soc * 0.01  # band missed


def test_dp_prefers_charge_sustaining_cheap_points():
    # Convex fuel: spreading engine power evenly beats bursts; DP must find the flat schedule.
    powers = np.arange(0.0, 4001.0, 500.0)
    model = ToyStages([2000.0] * 4, powers, soc_per_w=0.005 / 500.0, idle_g=0.0, quad=1e-7)
    grid = soc_grid(0.5, 0.7, 0.005)
    sol = solve_model(model, grid, 0.6, DPConfig(soc_step=0.005, terminal_tol=0.0))
    np.testing.assert_allclose(sol.commands_w, 2000.0)


def test_interp_uniform_is_linear_and_strict_about_infinity():
    vals = np.array([0.0, 1.0, np.inf, 3.0])
    out = interp_uniform(vals, 0.0, 0.1, np.array([0.05, 0.1, 0.16, -0.5, 0.26, 0.3, 0.14]))
    assert out[0] == pytest.approx(0.5)
    assert out[1] == pytest.approx(1.0)
    assert np.isinf(out[2]) and np.isinf(out[3])   # nearer node infeasible / outside the grid
    assert out[4] == pytest.approx(3.0)            # nearer node feasible: its value
    assert out[5] == pytest.approx(3.0)
    assert out[6] == pytest.approx(1.0)


def test_anchored_grid_puts_soc0_and_band_edges_on_nodes():
    g = soc_grid(0.3, 0.8, 0.001, anchor=0.6234)
    assert g[0] <= 0.3 and g[-1] >= 0.8 and g[0] > 0.3 - 0.001 and g[-1] < 0.8 + 0.001
    assert np.min(np.abs(g - 0.6234)) < 1e-12
    assert np.min(np.abs(g - (0.6234 - 0.002))) < 1e-12


def test_grids_cover_the_window_with_the_requested_spacing():
    g = soc_grid(0.4, 0.8, 0.001)
    assert g[0] == 0.4 and g[-1] == 0.8 and np.diff(g).max() <= 0.001 + 1e-12
    p = power_grid(56e3, 1e3)
    assert p.size == 57 and p[0] == 0.0 and p[-1] == 56e3
    with pytest.raises(ValueError, match="soc_max"):
        soc_grid(0.8, 0.4, 0.001)


def test_policies_implement_the_protocol():
    inp = PolicyInput(step=np.array([0, 2, 9]), t_s=np.zeros(3), speed_mps=np.zeros(3),
                      accel_mps2=np.zeros(3), soc=np.full(3, 0.6))
    seq = SequencePolicy(np.array([1.0, 2.0, 3.0]))
    assert isinstance(seq, Policy) and isinstance(ConstantPolicy(), Policy)
    np.testing.assert_array_equal(seq.act(inp), [1.0, 3.0, 0.0])
    assert isinstance(DPReplayPolicy(np.ones(3)), Policy)
    with pytest.raises(ValueError, match="same shape"):
        PolicyInput(step=np.zeros(2), t_s=np.zeros(3), speed_mps=np.zeros(3),
                    accel_mps2=np.zeros(3), soc=np.zeros(3))
