"""Deterministic dynamic programming: the fuel-optimal (or reward-optimal) engine power schedule.

The state is the battery SoC on a uniform grid over the allowed window (default ΔSoC = 0.001,
anchored so the terminal target is a node), the control the engine power command on a grid (default 0, 1, …,
56 kW; 0 W = engine off). The backward recursion

    J_N(s) = P · max(0, |s − SoC_0| − tol)            (soft terminal constraint, P ≫ fuel value)
    J_k(s) = min_u [ c_k(s, u) + J_{k+1}(f_k(s, u)) ]

interpolates J_{k+1} linearly between grid nodes. The stage cost c_k and transition f_k are the
simulator's own (:mod:`hev_sim.control.baselines.dp.stages`): only commands the battery accepts without
re-projection are searched (all of them with ``projected_commands``), and traction demand the
powertrain cannot deliver is penalised (``unmet_penalty_g_per_j``), so DP meets it whenever any
command can. The forward pass starts at SoC_0, re-evaluates every command at the *actual* SoC
through the same simulator step and picks the one minimising stage cost + interpolated
cost-to-go — so the optimal commands, replayed through ``Powertrain.step``, reproduce the DP
trajectory exactly. The solution is *feasible* when the replayed terminal SoC lies within
SoC_0 ± ``terminal_tol``; it is reported infeasible otherwise.

Speed: the drivetrain part of a step does not depend on SoC; it is evaluated once per step for the
power grid and only the battery over the (power × SoC) grid. Results are cached by
:func:`hev_sim.control.baselines.dp.cache.solve_cached` (atomic writes) for the study.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal, Optional, Protocol

import numpy as np

from hev_sim.control.baselines.dp.grid import interp_uniform, terminal_cost
from hev_sim.control.baselines.dp.stages import build_stages
from hev_sim.control.policy import SequencePolicy


@dataclass(frozen=True)
class DPConfig:
    """Grid and cost of the dynamic-programming baseline."""

    soc_step: float = field(default=0.001, metadata={"range": (1e-5, 0.1)})
    """SoC grid spacing ΔSoC (0.001 by default; docs/baselines.md)."""
    soc_min: Optional[float] = None
    """Lower end of the SoC grid; None = the battery's lower SoC limit."""
    soc_max: Optional[float] = None
    """Upper end of the SoC grid; None = the battery's upper SoC limit."""
    power_step_w: float = field(default=1000.0, metadata={"range": (1.0, 56e3)})
    """Engine power grid spacing, W (1 kW by default)."""
    power_max_w: Optional[float] = None
    """Top of the engine power grid, W; None = the engine's rated power (56 kW)."""
    terminal_tol: float = field(default=0.002, metadata={"range": (0.0, 0.5)})
    """Terminal constraint |SoC_N − SoC_0| ≤ terminal_tol (two grid steps by default)."""
    cost: Literal["fuel", "reward"] = "fuel"
    """Stage cost: fuel mass (g), or the negated paper reward (hev_sim.envs.reward)."""
    unmet_penalty_g_per_j: float = field(default=1e-2, metadata={"range": (0.0, 1e6)})
    """Penalty on traction energy not delivered, g/J (≈ 400× fuel's energy cost: never worth it)."""
    terminal_penalty_g_per_soc: float = field(default=1e5, metadata={"range": (0.0, 1e12)})
    """Terminal cost per unit SoC outside the band, g (≈ 300× the fuel value of charge)."""
    charge_neutral_command: bool = True
    """Also search, each step, the engine power at which the battery neither charges nor discharges."""
    projected_commands: bool = False
    """Also search commands the powertrain re-projects onto a battery limit (exact, ~5× slower)."""


_TERMINAL_SLACK = 1e-6
"""Round-off slack on the terminal-band check (SoC units)."""


class StageModel(Protocol):
    """Stage cost and transition of one cycle, evaluated on a (power, SoC) grid."""

    n_steps: int
    """Number of decision steps."""
    power_grid_w: np.ndarray
    """The fixed engine power grid, W, shape (n_p,)."""

    def commands(self, k: int) -> np.ndarray:
        """Engine power commands searched at step k, W, shape (n_k,) (the grid, possibly more)."""

    def stage(self, k: int, soc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(cost, soc_next, fuel_g)`` of shape (n_k, len(soc)) for step k."""


@dataclass(frozen=True)
class DPSolution:
    """The DP optimum of one cycle: the forward-pass trajectory and its bookkeeping."""

    cycle_name: str
    """Cycle the solution belongs to."""
    soc0: float
    """Initial SoC."""
    soc_end: float
    """Terminal SoC target (= soc0 unless asked otherwise)."""
    commands_w: np.ndarray
    """Optimal engine power command per step, W, shape (n_steps,)."""
    soc: np.ndarray
    """SoC along the forward pass, shape (n_steps + 1,)."""
    fuel_g: float
    """Fuel over the cycle along the forward pass, g."""
    cost: float
    """Total stage cost along the forward pass (g for fuel; −Σ reward for the reward cost)."""
    cost_to_go0: float
    """Backward-recursion value J_0(SoC_0) (interpolated); ≈ cost up to interpolation error."""
    feasible: bool
    """True when the terminal constraint is met and every step had a finite cost-to-go."""
    solve_time_s: float
    """Wall time of backward + forward pass, s."""
    n_soc: int
    """Number of SoC grid nodes."""
    n_power: int
    """Number of engine power grid nodes."""
    config: DPConfig
    """The configuration that produced it."""

    def policy(self) -> SequencePolicy:
        """The open-loop replay of ``commands_w`` as a :class:`hev_sim.control.policy.Policy`."""
        return DPReplayPolicy(self.commands_w)


class DPReplayPolicy(SequencePolicy):
    """Replays a DP solution's optimal commands (open loop, indexed by step)."""


def backward(model: StageModel, grid: np.ndarray, terminal: np.ndarray) -> np.ndarray:
    """Backward recursion; returns the cost-to-go table, shape (n_steps + 1, n_soc).

    Args:
        model: stage cost and transitions.
        grid: uniform SoC grid, shape (n_soc,).
        terminal: terminal cost J_N on the grid (∞ = infeasible).
    """
    lo, step = float(grid[0]), float(grid[1] - grid[0])
    J = np.empty((model.n_steps + 1, grid.size))
    J[-1] = terminal
    for k in range(model.n_steps - 1, -1, -1):
        cost, soc_next, _ = model.stage(k, grid)
        total = cost + interp_uniform(J[k + 1], lo, step, soc_next)
        J[k] = total.min(axis=0)
    return J


def forward(model: StageModel, grid: np.ndarray, J: np.ndarray, soc0: float):
    """Forward pass from ``soc0`` following the cost-to-go ``J``.

    Returns:
        (commands_w, soc, fuel_g, cost, all_finite): per-step optimal commands (W), the SoC path
        (n_steps + 1,), and per-step fuel (g) and stage cost; all_finite is False if some step
        had no command with a finite cost-to-go (it then takes the least-infeasible one).
    """
    lo, step = float(grid[0]), float(grid[1] - grid[0])
    n = model.n_steps
    commands, socs = np.empty(n), np.empty(n + 1)
    fuel, costs = np.empty(n), np.empty(n)
    socs[0], all_finite = soc0, True
    for k in range(n):
        cost, soc_next, fuel_g = (a[:, 0] for a in model.stage(k, np.array([socs[k]])))
        total = cost + interp_uniform(J[k + 1], lo, step, soc_next)
        if not np.isfinite(total).any():
            all_finite = False
            dist = np.abs(soc_next - socs[0])
            total = np.where(np.isfinite(cost), dist, np.inf)
        j = int(np.argmin(total))
        commands[k], socs[k + 1], fuel[k], costs[k] = model.commands(k)[j], soc_next[j], fuel_g[j], cost[j]
    return commands, socs, fuel, costs, all_finite


def solve_model(model: StageModel, grid: np.ndarray, soc0: float, config: DPConfig,
                cycle_name: str = "", soc_end: float | None = None) -> DPSolution:
    """Solve DP for an arbitrary :class:`StageModel` on the SoC grid ``grid``.

    ``soc_end`` (default ``soc0``) is the terminal target: the band is soc_end ± terminal_tol.
    """
    soc_end = float(soc0 if soc_end is None else soc_end)
    if not grid[0] - 1e-12 <= soc0 <= grid[-1] + 1e-12:
        raise ValueError(f"soc0={soc0} is outside the DP SoC grid [{grid[0]}, {grid[-1]}]; "
                         "choose soc0 inside the battery's allowed window")
    t0 = time.perf_counter()
    J = backward(model, grid, terminal_cost(grid, soc_end, config.terminal_tol,
                                             config.terminal_penalty_g_per_soc))
    commands, socs, fuel, costs, finite = forward(model, grid, J, soc0)
    elapsed = time.perf_counter() - t0
    j0 = float(interp_uniform(J[0], float(grid[0]), float(grid[1] - grid[0]), np.array([soc0]))[0])
    ok = finite and abs(socs[-1] - soc_end) <= config.terminal_tol + _TERMINAL_SLACK
    return DPSolution(cycle_name=cycle_name, soc0=float(soc0), soc_end=soc_end,
                      commands_w=commands, soc=socs,
                      fuel_g=float(fuel.sum()), cost=float(costs.sum()), cost_to_go0=j0,
                      feasible=bool(ok), solve_time_s=elapsed, n_soc=int(grid.size),
                      n_power=int(model.power_grid_w.size), config=config)


def solve(cycle, vehicle=None, soc0: float = 0.6, config: DPConfig | None = None,
          reward_config=None, soc_end: float | None = None) -> DPSolution:
    """DP optimum of ``cycle`` for ``vehicle`` (a ``Powertrain``; default ``Powertrain()``).

    Args:
        cycle: a :class:`hev_sim.cycles.cycle.Cycle`.
        vehicle: the powertrain simulator; None builds the default Prius.
        soc0: initial SoC, also the terminal target (0–1).
        config: grid and cost; None = :class:`DPConfig` defaults.
        reward_config: ``hev_sim.envs.reward.RewardConfig`` for ``config.cost == "reward"``.
        soc_end: terminal SoC target; None = soc0 (charge-sustaining). Another policy's final SoC
            gives the like-for-like optimum to compare it with.

    Returns:
        The :class:`DPSolution`; check ``feasible``.
    """
    config = config or DPConfig()
    # Anchor the grid at the terminal target so the band edges soc_end ± tol are nodes (the
    # terminal cost's kinks are then represented exactly by linear interpolation).
    anchor = soc0 if soc_end is None else soc_end
    model, grid = build_stages(cycle, vehicle, config, reward_config, soc0=anchor)
    return solve_model(model, grid, soc0, config, cycle_name=getattr(cycle, "name", ""),
                       soc_end=soc_end)
