"""Deterministic dynamic programming: the fuel-optimal (or reward-optimal) engine power schedule.

The state is the battery SoC on a uniform grid over the allowed window (default ΔSoC = 0.001,
anchored so the terminal target is a node), the control the engine power command on a grid (default 0, 1, …,
56 kW; 0 W = engine off). The backward recursion

    J_N(s) = P · max(0, |s − SoC_0| − tol)            (soft terminal constraint, P ≫ fuel value)
    J_k(s) = min_u [ c_k(s, u) + J_{k+1}(f_k(s, u)) ]

interpolates J_{k+1} linearly between grid nodes. The stage cost c_k and transition f_k are the
simulator's own (:mod:`hev_sim.baselines.dp_stages`): only commands the battery accepts without
re-projection are searched (all of them with ``projected_commands``), and traction demand the
powertrain cannot deliver is penalised (``unmet_penalty_g_per_j``), so DP meets it whenever any
command can. The forward pass starts at SoC_0, re-evaluates every command at the *actual* SoC
through the same simulator step and picks the one minimising stage cost + interpolated
cost-to-go — so the optimal commands, replayed through ``Powertrain.step``, reproduce the DP
trajectory exactly. The solution is *feasible* when the replayed terminal SoC lies within
SoC_0 ± ``terminal_tol``; it is reported infeasible otherwise.

Speed: the drivetrain part of a step does not depend on SoC; it is evaluated once per step for the
power grid and only the battery over the (power × SoC) grid. Results are cached by
:func:`solve_cached` (atomic writes) for the study.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Optional, Protocol

import numpy as np

from hev_sim.configtools import atomic_write_text
from hev_sim.policy import SequencePolicy


@dataclass(frozen=True)
class DPConfig:
    """Grid and cost of the dynamic-programming baseline."""

    soc_step: float = field(default=0.001, metadata={"range": (1e-5, 0.1)})
    """SoC grid spacing ΔSoC (issue 3: ≤ 0.001 by default)."""
    soc_min: Optional[float] = None
    """Lower end of the SoC grid; None = the battery's lower SoC limit."""
    soc_max: Optional[float] = None
    """Upper end of the SoC grid; None = the battery's upper SoC limit."""
    power_step_w: float = field(default=1000.0, metadata={"range": (1.0, 56e3)})
    """Engine power grid spacing, W (issue 3: 1 kW)."""
    power_max_w: Optional[float] = None
    """Top of the engine power grid, W; None = the engine's rated power (56 kW)."""
    terminal_tol: float = field(default=0.002, metadata={"range": (0.0, 0.5)})
    """Terminal constraint |SoC_N − SoC_0| ≤ terminal_tol (two grid steps by default)."""
    cost: Literal["fuel", "reward"] = "fuel"
    """Stage cost: fuel mass (g), or the negated paper reward (hev_sim.reward)."""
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
        """The open-loop replay of ``commands_w`` as a :class:`hev_sim.policy.Policy`."""
        return DPReplayPolicy(self.commands_w)


class DPReplayPolicy(SequencePolicy):
    """Replays a DP solution's optimal commands (open loop, indexed by step)."""


def soc_grid(soc_min: float, soc_max: float, soc_step: float, anchor: float | None = None
             ) -> np.ndarray:
    """Uniform SoC grid covering [soc_min, soc_max] with spacing ≤ soc_step.

    Without ``anchor`` the grid runs from soc_min to soc_max exactly. With ``anchor`` (SoC_0) the
    nodes are anchor + i·soc_step, extended to the first node at or beyond each end, so SoC_0 and
    the terminal band edges SoC_0 ± m·soc_step are nodes.
    """
    if not soc_max > soc_min:
        raise ValueError(f"DPConfig: soc_max ({soc_max}) must exceed soc_min ({soc_min})")
    if anchor is None:
        n = int(np.ceil((soc_max - soc_min) / soc_step - 1e-9)) + 1
        return np.linspace(soc_min, soc_max, n)
    below = int(np.ceil((anchor - soc_min) / soc_step - 1e-9))
    above = int(np.ceil((soc_max - anchor) / soc_step - 1e-9))
    return anchor + soc_step * np.arange(-below, above + 1)


def power_grid(power_max_w: float, power_step_w: float) -> np.ndarray:
    """Engine power grid 0, step, …, power_max_w (W); 0 W is engine off."""
    n = int(np.floor(power_max_w / power_step_w + 1e-9)) + 1
    grid = np.arange(n) * power_step_w
    if grid[-1] < power_max_w - 1e-9:
        grid = np.append(grid, power_max_w)
    return grid


def interp_uniform(values: np.ndarray, lo: float, step: float, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (on lo + i·step) at ``x``; ∞ outside the grid.

    Next to an infeasible (∞) node the value of the *nearer* node is used: a point within half a
    cell of a feasible node counts as feasible. (Requiring both neighbours finite would erode the
    feasible set by up to a cell per step wherever the transition is forced — e.g. regenerative
    braking, when every command gives the same SoC change — and make long cycles infeasible.)
    """
    n = values.shape[0]
    pos = (x - lo) / step
    outside = (pos < -1e-7) | (pos > n - 1 + 1e-7)
    pos = np.clip(pos, 0.0, n - 1)
    i0 = np.minimum(pos.astype(np.intp), n - 2)
    w = pos - i0
    a, b = values[i0], values[i0 + 1]
    with np.errstate(invalid="ignore"):
        out = (1.0 - w) * a + w * b
    bad = ~np.isfinite(out)
    if bad.any():
        near = np.where(w[bad] <= 0.5, a[bad], b[bad])
        out[bad] = near
    out[outside] = np.inf
    return out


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


def terminal_cost(grid: np.ndarray, soc0: float, tol: float, penalty_per_soc: float) -> np.ndarray:
    """J_N: 0 inside |SoC − SoC_0| ≤ tol, rising linearly at ``penalty_per_soc`` outside.

    A soft (finite, piecewise-linear) terminal constraint: linear interpolation reproduces it
    exactly, so it propagates without erosion through stretches where the SoC change is forced.
    The slope is far above the fuel value of charge, so DP leaves the band only if it must;
    :func:`solve_model` then reports the solution infeasible.
    """
    return penalty_per_soc * np.maximum(np.abs(grid - soc0) - tol, 0.0)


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
        cycle: a :class:`hev_sim.cycles.Cycle`.
        vehicle: the powertrain simulator; None builds the default Prius.
        soc0: initial SoC, also the terminal target (0–1).
        config: grid and cost; None = :class:`DPConfig` defaults.
        reward_config: ``hev_sim.reward.RewardConfig`` for ``config.cost == "reward"``.
        soc_end: terminal SoC target; None = soc0 (charge-sustaining). Another policy's final SoC
            gives the like-for-like optimum to compare it with.

    Returns:
        The :class:`DPSolution`; check ``feasible``.
    """
    from hev_sim.baselines.dp_stages import build_stages

    config = config or DPConfig()
    # Anchor the grid at the terminal target so the band edges soc_end ± tol are nodes (the
    # terminal cost's kinks are then represented exactly by linear interpolation).
    anchor = soc0 if soc_end is None else soc_end
    model, grid = build_stages(cycle, vehicle, config, reward_config, soc0=anchor)
    return solve_model(model, grid, soc0, config, cycle_name=getattr(cycle, "name", ""),
                       soc_end=soc_end)


# ----------------------------------------------------------------------------------------------
# Cache: the study solves DP for NEDC and every source cycle; solutions are reused across runs.

CACHE_FORMAT_VERSION = 2
"""Bumped whenever the solver or the cached layout changes (old entries are then ignored)."""
DEFAULT_CACHE_DIR = Path("runs") / "dp_cache"
"""Default cache folder, relative to the working directory."""


def _fingerprint(obj, h) -> None:
    """Feed a stable description of ``obj`` (dataclasses, arrays, scalars) into hash ``h``."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__name__.encode())
        for f in dataclasses.fields(obj):
            h.update(f.name.encode())
            _fingerprint(getattr(obj, f.name), h)
    elif isinstance(obj, np.ndarray):
        h.update(str(obj.dtype).encode() + str(obj.shape).encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, (list, tuple)):
        for x in obj:
            _fingerprint(x, h)
    elif isinstance(obj, dict):
        for k in sorted(obj):
            h.update(str(k).encode())
            _fingerprint(obj[k], h)
    else:
        h.update(repr(obj).encode())


def cache_key(cycle, vehicle, soc0: float, config: DPConfig, reward_config=None,
              soc_end: float | None = None) -> str:
    """Hex digest identifying a DP problem (cycle trace, vehicle params, SoC_0/end, configs)."""
    h = hashlib.sha256(f"dp-v{CACHE_FORMAT_VERSION}".encode())
    _fingerprint([cycle.name, float(cycle.dt_s), np.asarray(cycle.trace_speed_mps), float(soc0),
                  float(soc0 if soc_end is None else soc_end), config, reward_config,
                  vehicle.params], h)
    return h.hexdigest()[:20]


def _save(sol: DPSolution, stem: Path) -> None:
    meta = {f.name: getattr(sol, f.name) for f in dataclasses.fields(sol)
            if f.name not in ("commands_w", "soc", "config")}
    meta["config"] = dataclasses.asdict(sol.config)
    fd, tmp = tempfile.mkstemp(dir=stem.parent, prefix=f".{stem.name}.", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, commands_w=sol.commands_w, soc=sol.soc)
        os.replace(tmp, stem.with_suffix(".npz"))
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    atomic_write_text(stem.with_suffix(".json"), json.dumps(meta, indent=2))


def _load(stem: Path) -> DPSolution | None:
    try:
        meta = json.loads(stem.with_suffix(".json").read_text())
        with np.load(stem.with_suffix(".npz")) as z:
            arrays = {"commands_w": z["commands_w"], "soc": z["soc"]}
    except (OSError, ValueError, KeyError):
        return None
    try:
        meta["config"] = DPConfig(**meta["config"])
        return DPSolution(**meta, **arrays)
    except (TypeError, KeyError):   # written by another layout: ignore it, the caller re-solves
        return None


def solve_cached(cycle, vehicle=None, soc0: float = 0.6, config: DPConfig | None = None,
                 cache_dir: str | os.PathLike | None = None, reward_config=None,
                 soc_end: float | None = None) -> DPSolution:
    """:func:`solve`, memoised on disk under ``cache_dir`` (default ``runs/dp_cache``).

    The entry is keyed by :func:`cache_key` (cycle trace, vehicle parameters, SoC_0, configs,
    format version), written atomically (``<key>.npz`` then ``<key>.json``; an entry counts only
    once its JSON exists), so concurrent or interrupted runs never read a half-written solution.
    """
    if vehicle is None:
        from hev_sim.powertrain import Powertrain
        vehicle = Powertrain()
    config = config or DPConfig()
    folder = Path(cache_dir) if cache_dir is not None else DEFAULT_CACHE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    key = cache_key(cycle, vehicle, soc0, config, reward_config, soc_end)
    stem = folder / f"{cycle.name}-{key}"
    cached = _load(stem)
    if cached is not None:
        return cached
    sol = solve(cycle, vehicle, soc0, config, reward_config, soc_end)
    _save(sol, stem)
    return sol
