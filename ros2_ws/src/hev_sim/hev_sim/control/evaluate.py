"""Run any :class:`hev_sim.control.policy.Policy` over whole cycles and summarise it in one typed result.

``evaluate(policy, cycle, vehicle, soc0)`` steps ``vehicle.step`` (the backward-facing
``Powertrain``) with the policy's engine power command every step and returns an
:class:`EvalResult`: fuel (g, L, L/100 km), SoC-corrected fuel, final SoC, the paper reward (sum
and per-step mean), engine starts, time spent at each limit, unmet traction energy and the
per-step :class:`Trajectory`.

Vectorised: ``soc0`` may be an array (N vehicles on one cycle) and :func:`evaluate_many` runs N
cycles of different lengths at once (padded with standstill; each result is cut to its cycle).
The policy is called once per step with arrays of shape (N,).

Fuel accounting has one home, :mod:`hev_sim.model.accounting` (LHV, density, SoC correction: the
battery energy difference ΔE = capacity·V_nom·ΔSoC converted to fuel at a stated efficiency);
the reward is :func:`hev_sim.envs.reward.paper_reward`, called exactly as the env calls it.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np

from hev_sim.control.policy import Policy, PolicyInput
from hev_sim.control.usage import engine_starts
from hev_sim.envs.reward import RewardConfig
from hev_sim.envs.step import drive_step
from hev_sim.model import accounting
from hev_sim.model.operating_point import Limit
from hev_sim.model.powertrain import Powertrain


@dataclass(frozen=True)
class Trajectory:
    """Per-step record of one run (arrays of shape (n_steps,) unless noted)."""

    t_s: np.ndarray
    """Step start time, s."""
    speed_mps: np.ndarray
    """Speed during the step, m/s."""
    accel_mps2: np.ndarray
    """Acceleration during the step, m/s²."""
    soc: np.ndarray
    """SoC at the start of each step plus the final one, shape (n_steps + 1,)."""
    power_eng_cmd_w: np.ndarray
    """Engine power commanded by the policy, W."""
    power_eng_w: np.ndarray
    """Engine power applied by the simulator (after projection), W."""
    fuel_g: np.ndarray
    """Fuel burnt in the step, g."""
    power_batt_w: np.ndarray
    """Battery terminal power, W (+ discharging)."""
    power_wheel_w: np.ndarray
    """Wheel power demand, W (+ traction)."""
    power_unmet_w: np.ndarray
    """Traction demand not delivered, W (≥ 0)."""
    eng_on: np.ndarray
    """Engine running (bool)."""
    limit_flags: np.ndarray
    """Bits of ``hev_sim.model.powertrain.Limit`` active in the step (int)."""
    reward: np.ndarray
    """Paper reward of the step (hev_sim.envs.reward.paper_reward)."""

    def to_columns(self) -> dict[str, np.ndarray]:
        """Column name → per-step array (soc as soc_start/soc_end), for CSV writing."""
        cols = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "soc"}
        return {"t_s": cols.pop("t_s"), "soc_start": self.soc[:-1], "soc_end": self.soc[1:], **cols}


UNMET_TOLERANCE_W = 1.0
"""A step's traction shortfall above this counts it as infeasible, W (float noise below)."""


def infeasible_warning(result, cycle_name: str) -> str | None:
    """A loud one-line warning when some steps of ``result`` could not follow the cycle."""
    share = result.infeasible_share
    if share <= 0:
        return None
    return (f"WARNING: {cycle_name}: {100 * share:.1f} % of steps could not deliver the traction "
            f"demand (unmet {result.unmet_traction_j / 1e3:.1f} kJ); the fuel figure is for a "
            f"slower drive than the cycle and not comparable")


@dataclass(frozen=True)
class EvalResult:
    """Summary of one policy over one cycle, with its trajectory."""

    policy: str
    """Name of the policy (class name unless given)."""
    cycle: str
    """Cycle name."""
    soc0: float
    """Initial SoC."""
    soc_final: float
    """SoC at the end of the cycle."""
    fuel_g: float
    """Fuel burnt, g."""
    fuel_l: float
    """Fuel burnt, L (density from hev_sim.model.accounting)."""
    fuel_l_per_100km: float
    """Raw fuel economy, L/100 km."""
    fuel_g_corrected: float
    """Fuel corrected to zero SoC change, g (hev_sim.model.accounting.soc_corrected_fuel_g)."""
    fuel_l_per_100km_corrected: float
    """SoC-corrected fuel economy, L/100 km."""
    distance_m: float
    """Distance driven, m."""
    duration_s: float
    """Cycle duration, s."""
    reward_sum: float
    """Sum of the paper reward over the cycle."""
    reward_mean: float
    """Per-step mean of the paper reward."""
    engine_starts: int
    """Number of off→on engine transitions (engine off before the first step)."""
    time_at_limit_s: dict
    """Limit name (hev_sim.model.powertrain.Limit member) → time spent at that bound, s."""
    unmet_traction_j: float
    """Traction energy demanded but not delivered, J."""
    trajectory: Trajectory
    """The per-step record."""

    @property
    def delta_soc(self) -> float:
        """soc_final − soc0."""
        return self.soc_final - self.soc0

    @property
    def infeasible_share(self) -> float:
        """Fraction of steps whose traction demand the vehicle could not deliver (0–1).

        Above 0 the fuel figure is for a slower drive than the cycle's: report it with the share.
        """
        unmet = np.asarray(self.trajectory.power_unmet_w)
        return float(np.mean(unmet > UNMET_TOLERANCE_W)) if unmet.size else 0.0

    def summary(self) -> dict:
        """Flat scalar dict (no trajectory) for tables and JSON; limits as ``limit_<NAME>_s``."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("trajectory", "time_at_limit_s")}
        out["delta_soc"] = self.delta_soc
        out["infeasible_share"] = self.infeasible_share
        out.update({f"limit_{k}_s": v for k, v in self.time_at_limit_s.items()})
        return out


def _limit_members():
    return [m for m in Limit if m.name and m.value and (m.value & (m.value - 1)) == 0]


_RECORDED = ("power_eng_w", "fuel_g", "power_batt_w", "power_wheel_w", "power_unmet_w",
             "eng_on", "limit_flags")


def rollout(policy: Policy, speed_mps: np.ndarray, accel_mps2: np.ndarray, soc0: np.ndarray,
            vehicle, dt_s: float = 1.0, reward_config=None, obs_fn=None) -> dict[str, np.ndarray]:
    """Step N vehicles through T steps; arrays (N, T) in, dict of (N, T) arrays out.

    ``soc`` comes back with shape (N, T + 1). ``obs_fn(soc, speed, accel) -> (N, 3)``, when given,
    fills ``PolicyInput.obs`` (e.g. ``ObsNorm.normalise``).
    """
    n, t_len = speed_mps.shape
    soc = np.empty((n, t_len + 1))
    soc[:, 0] = soc0
    rec = {k: [] for k in (*_RECORDED, "power_eng_cmd_w", "reward")}
    policy.reset()
    for k in range(t_len):
        v, a, s = speed_mps[:, k], accel_mps2[:, k], soc[:, k]
        inp = PolicyInput(step=np.full(n, k), t_s=np.full(n, k * dt_s), speed_mps=v,
                          accel_mps2=a, soc=s, obs=None if obs_fn is None else obs_fn(s, v, a))
        cmd = np.broadcast_to(np.asarray(policy.act(inp), dtype=float), (n,))
        r, reward, _ = drive_step(vehicle, v, a, cmd, s, dt_s, reward_config)
        soc[:, k + 1] = r.soc_next
        for name in _RECORDED:
            rec[name].append(np.broadcast_to(np.asarray(getattr(r, name)), (n,)))
        rec["power_eng_cmd_w"].append(cmd)
        rec["reward"].append(np.broadcast_to(np.asarray(reward, dtype=float), (n,)))
    out = {k: np.stack(v, axis=1) for k, v in rec.items()}
    out["soc"] = soc
    return out


def _summarise(name: str, cycle, rows: dict[str, np.ndarray], n: int, dt_s: float,
               battery_params, soc0: float) -> EvalResult:
    sl = {k: v[:n] for k, v in rows.items() if k != "soc"}
    socs = rows["soc"][: n + 1]
    traj = Trajectory(t_s=np.asarray(cycle.time_s)[:n], speed_mps=np.asarray(cycle.speed_mps)[:n],
                      accel_mps2=np.asarray(cycle.accel_mps2)[:n], soc=socs, **sl)
    fuel_g = float(sl["fuel_g"].sum())
    dist = float(cycle.distance_m)
    corrected = float(accounting.soc_corrected_fuel_g(fuel_g, soc0, float(socs[-1]), battery_params))
    on = sl["eng_on"].astype(bool)
    starts = engine_starts(on)
    flags = sl["limit_flags"].astype(np.int64)
    limits = {m.name: float(np.count_nonzero(flags & int(m.value)) * dt_s) for m in _limit_members()}
    return EvalResult(
        policy=name, cycle=cycle.name, soc0=float(soc0), soc_final=float(socs[-1]), fuel_g=fuel_g,
        fuel_l=float(accounting.fuel_g_to_l(fuel_g)),
        fuel_l_per_100km=float(accounting.fuel_l_per_100km(fuel_g, dist)),
        fuel_g_corrected=corrected,
        fuel_l_per_100km_corrected=float(accounting.fuel_l_per_100km(corrected, dist)),
        distance_m=dist, duration_s=float(n * dt_s), reward_sum=float(sl["reward"].sum()),
        reward_mean=float(sl["reward"].mean()), engine_starts=starts, time_at_limit_s=limits,
        unmet_traction_j=float(sl["power_unmet_w"].sum() * dt_s), trajectory=traj)


def _default_vehicle(vehicle):
    if vehicle is not None:
        return vehicle
    return Powertrain()


def evaluate(policy: Policy, cycle, vehicle=None, soc0=0.6, *, reward_config=None,
             name: str | None = None, obs_fn=None):
    """Run ``policy`` over ``cycle`` from ``soc0``.

    Args:
        policy: any :class:`hev_sim.control.policy.Policy`.
        cycle: a :class:`hev_sim.cycles.cycle.Cycle`.
        vehicle: the ``Powertrain``; None = the default Prius.
        soc0: initial SoC (0–1); an array of N values runs N vehicles at once.
        reward_config: ``hev_sim.envs.reward.RewardConfig`` for the reward columns.
        name: policy name in the result; None = the policy's class name.
        obs_fn: optional ``(soc, speed_mps, accel_mps2) -> (N, 3)`` normalised observation.

    Returns:
        An :class:`EvalResult` for scalar ``soc0``, else a list of N of them.
    """
    vehicle = _default_vehicle(vehicle)
    socs = np.atleast_1d(np.asarray(soc0, dtype=float))
    if np.any((socs < 0) | (socs > 1)):
        raise ValueError(f"evaluate: soc0 must lie in [0, 1], got {soc0}")
    n = socs.size
    v = np.broadcast_to(np.asarray(cycle.speed_mps), (n, cycle.n_steps))
    a = np.broadcast_to(np.asarray(cycle.accel_mps2), (n, cycle.n_steps))
    rows = rollout(policy, v, a, socs, vehicle, cycle.dt_s, reward_config, obs_fn)
    label = name or type(policy).__name__
    batt = vehicle.params.battery
    res = [_summarise(label, cycle, {k: x[i] for k, x in rows.items()}, cycle.n_steps,
                      cycle.dt_s, batt, socs[i]) for i in range(n)]
    return res[0] if np.ndim(soc0) == 0 else res


def evaluate_many(policy: Policy, cycles: Sequence, vehicle=None, soc0: float = 0.6, *,
                  reward_config=None, name: str | None = None, obs_fn=None) -> list[EvalResult]:
    """Run ``policy`` over several cycles at once (one vehicle per cycle, padded to the longest).

    All cycles must share ``dt_s``. Returns one :class:`EvalResult` per cycle, in order.
    """
    vehicle = _default_vehicle(vehicle)
    if len({c.dt_s for c in cycles}) != 1:
        raise ValueError("evaluate_many: all cycles must have the same dt_s; resample them first")
    t_len = max(c.n_steps for c in cycles)
    v, a = np.zeros((len(cycles), t_len)), np.zeros((len(cycles), t_len))
    for i, c in enumerate(cycles):
        v[i, : c.n_steps], a[i, : c.n_steps] = c.speed_mps, c.accel_mps2
    dt_s = cycles[0].dt_s
    rows = rollout(policy, v, a, np.full(len(cycles), float(soc0)), vehicle, dt_s,
                   reward_config, obs_fn)
    label = name or type(policy).__name__
    return [_summarise(label, c, {k: x[i] for k, x in rows.items()}, c.n_steps, dt_s,
                       vehicle.params.battery, soc0) for i, c in enumerate(cycles)]
