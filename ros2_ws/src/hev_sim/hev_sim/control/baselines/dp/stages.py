"""Stage models for :mod:`hev_sim.control.baselines.dp.solver`: the simulator evaluated on (power × SoC) grids.

:class:`PowertrainStages` calls ``Powertrain.step`` itself, broadcast over the engine power grid
(rows) and the SoC grid (columns) — so the DP's stage cost and transition *are* the simulator's,
including every projection onto limits. That is what makes the DP's optimal commands replay
exactly through :func:`hev_sim.control.evaluate.evaluate`.

Speed: most of a step (vehicle body, planetary gear, engine, MG1/MG2 maps) does not depend on SoC.
With ``fast=True`` (default, when the powertrain offers ``electrical_demand``) a step is split:
the drivetrain is evaluated once for the power grid (``Powertrain.electrical_demand``), the
battery's SoC-only power limits once per cycle for the SoC grid (``Battery.power_limits``), and
only ``Battery.step`` runs over the whole (power × SoC) grid. Pairs whose DC-bus demand lies
outside the battery limits — where the powertrain would re-project the engine power — are
re-evaluated with the full ``Powertrain.step``, so the result equals the simulator's everywhere
(``tests/test_baselines_stages.py`` checks it against the plain broadcast call).
"""
from __future__ import annotations

import numpy as np

from hev_sim.control.baselines.dp.grid import power_grid, soc_grid
from hev_sim.envs.reward import paper_reward
from hev_sim.model.maps import NUMPY_OPS
from hev_sim.model.operating_point import Limit
from hev_sim.model.powertrain import Powertrain
from hev_sim.model.states import BusDemand

_NEUTRAL_ITERATIONS = 3
"""Regula-falsi steps locating the charge-neutral engine power (bus power within ~1 W)."""
_SOC_MIN_NAMES = ("soc_min", "soc_low", "soc_lower")
_SOC_MAX_NAMES = ("soc_max", "soc_high", "soc_upper")


def _first_attr(obj, names: tuple[str, ...], what: str) -> float:
    for name in names:
        if hasattr(obj, name):
            return float(getattr(obj, name))
    raise ValueError(f"battery params {type(obj).__name__} have no {what} field (looked for "
                     f"{list(names)}); set DPConfig.soc_min / soc_max explicitly")


def soc_window(vehicle, config) -> tuple[float, float]:
    """The SoC grid's ends: the DPConfig values, or the battery's allowed window."""
    batt = vehicle.params.battery
    lo = config.soc_min if config.soc_min is not None else _first_attr(batt, _SOC_MIN_NAMES, "lower SoC limit")
    hi = config.soc_max if config.soc_max is not None else _first_attr(batt, _SOC_MAX_NAMES, "upper SoC limit")
    return float(lo), float(hi)


class PowertrainStages:
    """Stage cost c_k(SoC, u) and transition f_k(SoC, u) of a cycle from ``Powertrain.step``.

    Args:
        cycle: the :class:`hev_sim.cycles.cycle.Cycle`.
        vehicle: the ``Powertrain``.
        power_grid_w: engine power commands considered, W, shape (n_p,).
        cost: "fuel" (g) or "reward" (−paper reward, hev_sim.envs.reward).
        unmet_penalty_g_per_j: cost per J of undelivered traction demand.
        reward_config: ``hev_sim.envs.reward.RewardConfig`` for ``cost="reward"``.
        fast: use the SoC-independent drivetrain split (same results, several times faster).
        projected: also offer commands the powertrain re-projects onto a battery limit (their
            projected outcome); False keeps only commands the battery accepts as they are — unless
            no command of a SoC column does — which is much faster and loses only grid resolution.
        charge_neutral: add the step's charge-neutral command to the grid (see :meth:`commands`).
    """

    def __init__(self, cycle, vehicle, power_grid_w: np.ndarray, cost: str = "fuel",
                 unmet_penalty_g_per_j: float = 1e-2, reward_config=None, fast: bool = True,
                 projected: bool = False, charge_neutral: bool = True):
        if cost not in ("fuel", "reward"):
            raise ValueError(f"DPConfig.cost must be 'fuel' or 'reward', got {cost!r}")
        self.speed_mps = np.asarray(cycle.speed_mps, dtype=float)
        self.accel_mps2 = np.asarray(cycle.accel_mps2, dtype=float)
        self.dt_s = float(cycle.dt_s)
        self.n_steps = int(self.speed_mps.size)
        self.power_grid_w = np.asarray(power_grid_w, dtype=float)
        self.vehicle, self.cost_kind = vehicle, cost
        self.unmet_penalty = float(unmet_penalty_g_per_j)
        self.reward_config = reward_config
        self.fast = bool(fast) and hasattr(vehicle, "electrical_demand") and hasattr(vehicle, "battery")
        self._lim_soc: np.ndarray | None = None
        self._lim: tuple[np.ndarray, np.ndarray] | None = None
        self.projected = bool(projected)
        self.charge_neutral = bool(charge_neutral)
        self._commands: dict[int, np.ndarray] = {}
        self._batt_bits = int(Limit.BATT_POWER | Limit.BATT_CURRENT | Limit.SOC_LOW | Limit.SOC_HIGH)
        self.n_fallback = 0
        """Grid pairs re-evaluated with the full step (outside the battery limits), for profiling."""

    def _full(self, k: int, soc: np.ndarray) -> dict[str, np.ndarray]:
        grid = self.commands(k)
        r = self.vehicle.step(self.speed_mps[k], self.accel_mps2[k], grid[:, None],
                              soc[None, :], dt_s=self.dt_s)
        shape = (grid.size, soc.size)
        out = {n: np.broadcast_to(np.asarray(getattr(r, n), dtype=float), shape)
               for n in ("fuel_g", "soc_next", "power_batt_w", "power_unmet_w")}
        flags = np.broadcast_to(np.asarray(r.limit_flags, dtype=np.int64), shape)
        projected = (flags & self._batt_bits) != 0
        out["admissible"] = (~projected | projected.all(axis=0)[None, :]) if not self.projected \
            else np.ones(shape, dtype=bool)
        return out

    def commands(self, k: int) -> np.ndarray:
        """Engine power commands searched at step k, W: the grid, plus the charge-neutral one.

        With ``charge_neutral`` the command whose DC-bus power is zero (the engine exactly covers
        the drive, no battery round trip) is appended when the grid brackets it: a fixed 1 kW
        grid misses it by up to 500 W, and the round-trip loss of that mismatch costs ≈ 1 % of
        fuel on steady cycles (HWFET); with it the fuel converges with the power step.
        """
        if not self.charge_neutral:
            return self.power_grid_w
        cmds = self._commands.get(k)
        if cmds is None:
            cmds = self._commands[k] = self._with_neutral(k)
        return cmds

    def _with_neutral(self, k: int) -> np.ndarray:
        grid = self.power_grid_w
        v, a = self.speed_mps[k], self.accel_mps2[k]
        p_bus = np.asarray(self.vehicle.electrical_demand(v, a, grid).power_bus_w, float)
        cross = np.flatnonzero((p_bus[:-1] > 0.0) & (p_bus[1:] <= 0.0))
        if cross.size == 0:
            return grid
        j = int(cross[0])
        lo, hi, b_lo, b_hi = grid[j], grid[j + 1], p_bus[j], p_bus[j + 1]
        for _ in range(_NEUTRAL_ITERATIONS):   # regula falsi on the bus power
            p = lo + b_lo * (hi - lo) / (b_lo - b_hi)
            b = float(self.vehicle.electrical_demand(v, a, np.array([p])).power_bus_w[0])
            lo, b_lo, hi, b_hi = (p, b, hi, b_hi) if b > 0.0 else (lo, b_lo, p, b)
        return np.append(grid, p)

    def _limits(self, soc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._lim_soc is None or self._lim_soc.shape != soc.shape or not np.array_equal(self._lim_soc, soc):
            lim = self.vehicle.battery.power_limits(NUMPY_OPS, soc, self.dt_s)
            self._lim_soc = soc.copy()
            self._lim = (np.asarray(lim.power_min_w, float), np.asarray(lim.power_max_w, float))
        return self._lim

    def _split(self, k: int, soc: np.ndarray) -> dict[str, np.ndarray]:
        v, a, grid = self.speed_mps[k], self.accel_mps2[k], self.commands(k)
        d = self.vehicle.electrical_demand(v, a, grid)
        shape = (grid.size, soc.size)
        p_bus = np.broadcast_to(np.asarray(d.power_bus_w, float)[:, None], shape)
        lo, hi = self._limits(soc)
        # Battery maps are looked up once per SoC node: (n_p, 1) power × (1, n_soc) SoC broadcast.
        soc_next = self.vehicle.battery.step(NUMPY_OPS, p_bus[:, :1], soc[None, :], self.dt_s).soc_next
        out = {"power_batt_w": p_bus.copy(),
               "soc_next": np.array(np.broadcast_to(soc_next, shape)),
               "fuel_g": np.repeat(np.asarray(d.fuel_rate_g_s, float)[:, None] * self.dt_s, soc.size, 1),
               "power_unmet_w": np.repeat(np.asarray(d.power_unmet_w, float)[:, None], soc.size, 1)}
        out["admissible"] = np.ones(shape, dtype=bool)
        outside = (p_bus < lo[None, :]) | (p_bus > hi[None, :])
        if outside.any():
            need = outside if self.projected else outside & ~(~outside).any(axis=0)[None, :]
            out["admissible"] = ~outside | need
            if need.any():
                self._fallback(k, soc, grid, d, need, out)
        return out

    def _fallback(self, k: int, soc: np.ndarray, grid: np.ndarray, d: BusDemand, need: np.ndarray,
                  out: dict) -> None:
        """Full ``Powertrain.step`` for the ``need`` pairs, once per distinct drivetrain row.

        Engine-off rows (every command below the engine's on-threshold, or while braking) are
        identical, so one representative per SoC column is evaluated and scattered to the rest.
        """
        eng = np.asarray(d.power_eng_w, float)
        key = np.stack([np.asarray(d.power_bus_w, float), np.asarray(d.fuel_rate_g_s, float),
                        eng, np.where(eng > 0.0, grid, 0.0)], axis=1)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        rep = first[np.ravel(inverse)]
        jj, ii = np.nonzero(need)
        codes = rep[jj] * soc.size + ii
        uniq = np.unique(codes)
        rj, ri = np.divmod(uniq, soc.size)
        self.n_fallback += int(uniq.size)
        r = self.vehicle.step(self.speed_mps[k], self.accel_mps2[k], grid[rj], soc[ri], dt_s=self.dt_s)
        pos = np.searchsorted(uniq, codes)
        for name in ("power_batt_w", "soc_next", "fuel_g", "power_unmet_w"):
            out[name][jj, ii] = np.asarray(getattr(r, name), dtype=float)[pos]

    def outcomes(self, k: int, soc: np.ndarray) -> dict[str, np.ndarray]:
        """Simulator outcomes, each (n_p, n_soc): fuel_g, soc_next, power_batt_w, power_unmet_w,
        and ``admissible`` (False for commands the powertrain would re-project onto a battery
        limit, unless ``projected`` is set or no command in that SoC column avoids it)."""
        soc = np.atleast_1d(np.asarray(soc, dtype=float))
        return self._split(k, soc) if self.fast else self._full(k, soc)

    def stage(self, k: int, soc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(cost, soc_next, fuel_g)`` of shape (n_p, soc.size) for step k."""
        r = self.outcomes(k, soc)
        fuel, soc_next = r["fuel_g"], r["soc_next"]
        if self.cost_kind == "fuel":
            cost = fuel
        else:
            cost = -paper_reward(fuel, r["power_batt_w"], soc_next, self.dt_s, self.reward_config,
                                 speed_mps=self.speed_mps[k], soc_start=soc[None, :])[0]
        unmet = r["power_unmet_w"]
        if self.unmet_penalty > 0 and np.any(unmet > 0):
            cost = cost + self.unmet_penalty * unmet * self.dt_s
        return np.where(r["admissible"], cost, np.inf), soc_next, fuel


def build_stages(cycle, vehicle, config, reward_config=None, soc0: float | None = None):
    """The :class:`PowertrainStages` and SoC grid (anchored at ``soc0``) for a ``DPConfig``."""

    if vehicle is None:
        vehicle = Powertrain()
    p_max = config.power_max_w if config.power_max_w is not None else vehicle.params.engine.power_max_w
    lo, hi = soc_window(vehicle, config)
    model = PowertrainStages(cycle, vehicle, power_grid(float(p_max), config.power_step_w),
                             config.cost, config.unmet_penalty_g_per_j, reward_config,
                             projected=config.projected_commands,
                             charge_neutral=config.charge_neutral_command)
    return model, soc_grid(lo, hi, config.soc_step, anchor=soc0)
