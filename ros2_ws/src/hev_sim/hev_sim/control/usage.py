"""Where a policy's fuel goes: engine and battery usage over one evaluated run.

:func:`engine_usage` reads an :class:`hev_sim.control.evaluate.Trajectory` and returns a typed
:class:`EngineUsage`: how long the engine ran, how hard, how efficiently (engine work over the
fuel's chemical energy, LHV of :mod:`hev_sim.units`), and how much energy passed through the
battery. Two policies with the same SoC-corrected fuel can differ completely here: one runs the
engine often at low power (poor efficiency), another at good efficiency but cycles much energy
through the pack (each round trip loses to the motors and the battery resistance). DP shows the
balance a policy should aim for (``scripts/diagnose_policies.py`` prints them side by side).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hev_sim.units import FUEL_LHV_J_PER_G

LOW_POWER_W = 10e3
"""Engine power below which a running engine counts as lightly loaded, W (1NZ-FXE efficiency on
its best line falls from ≈ 0.35 at 12–16 kW to ≈ 0.31 at 4–8 kW in this model's map)."""


def engine_starts(eng_on) -> int:
    """Off → on transitions of a per-step engine-on record (engine off before the first step)."""
    on = np.asarray(eng_on, dtype=bool)
    return int(np.count_nonzero(on & ~np.concatenate(([False], on[:-1]))))


@dataclass(frozen=True)
class EngineUsage:
    """Engine and battery usage of one run (energies in J, powers in W, shares 0–1)."""

    on_share: float
    """Share of steps with the engine running."""
    starts: int
    """Off → on transitions (engine off before the first step)."""
    power_on_mean_w: float
    """Mean engine power over the steps it runs, W (0 when it never runs)."""
    efficiency: float
    """Engine work / fuel chemical energy (LHV), – (0 when no fuel was burnt)."""
    low_power_share: float
    """Share of steps with the engine running below ``low_power_w``."""
    energy_eng_j: float
    """Engine work, J."""
    energy_batt_out_j: float
    """Energy taken out of the battery at its terminals, J (≥ 0)."""
    energy_batt_in_j: float
    """Energy put into the battery at its terminals, J (≥ 0)."""


def engine_usage(traj, dt_s: float = 1.0, low_power_w: float = LOW_POWER_W) -> EngineUsage:
    """The :class:`EngineUsage` of a :class:`~hev_sim.control.evaluate.Trajectory`.

    Args:
        traj: the per-step record (``power_eng_w``, ``fuel_g``, ``power_batt_w`` with + =
            discharging, ``eng_on``).
        dt_s: step, s.
        low_power_w: threshold of :attr:`EngineUsage.low_power_share`, W.
    """
    if dt_s <= 0:
        raise ValueError(f"engine_usage: dt_s must be > 0 s, got {dt_s}")
    p_eng = np.asarray(traj.power_eng_w, dtype=float)
    on = np.asarray(traj.eng_on, dtype=bool)
    p_batt = np.asarray(traj.power_batt_w, dtype=float)
    fuel_j = float(np.sum(traj.fuel_g)) * FUEL_LHV_J_PER_G
    e_eng = float(p_eng.sum() * dt_s)
    n = max(p_eng.size, 1)
    return EngineUsage(
        on_share=float(on.sum() / n),
        starts=engine_starts(on),
        power_on_mean_w=float(p_eng[on].mean()) if on.any() else 0.0,
        efficiency=e_eng / fuel_j if fuel_j > 0 else 0.0,
        low_power_share=float(np.count_nonzero(on & (p_eng < low_power_w)) / n),
        energy_eng_j=e_eng,
        energy_batt_out_j=float(p_batt[p_batt > 0].sum() * dt_s),
        energy_batt_in_j=float(-p_batt[p_batt < 0].sum() * dt_s))
