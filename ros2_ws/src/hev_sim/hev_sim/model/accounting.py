"""Fuel accounting — the ONE home of fuel-equivalent conversion and SoC correction.

Every figure the project reports (env episode summaries, ``evaluate``, DP tables, the study)
goes through these functions, so "L/100 km, SoC-corrected" means the same thing everywhere.

Conventions:

* Fuel is gasoline, in grams; volume via :data:`hev_sim.units.FUEL_DENSITY_G_PER_L` (the fuel
  constants live in the leaf :mod:`hev_sim.units`).
* Battery energy is valued in fuel by **one** stated efficiency,
  :data:`FUEL_TO_BATTERY_EFFICIENCY` η: putting ``E`` joules into the pack costs
  ``E / (η · LHV)`` grams of fuel, and taking them out saves as much. η = 0.33 ≈ best engine
  efficiency 0.37 (1NZ-FXE best BSFC ≈ 224 g/kWh with this LHV) × MG1 peak efficiency 0.90 —
  the path a power-split HEV recharges along. It is the inverse of an ECMS equivalence factor
  s = 1/η ≈ 3, the upper end of the 2.5–3 range reported for charge-sustaining HEVs
  (Serrao, Onori & Rizzoni, J. Dyn. Sys. Meas. Control 133(3), 2011; Paganelli et al.,
  JSAE Review 23(4), 2002).
* SoC correction (cf. SAE J1711's net-energy-change correction): the pack's stored-energy change
  ``ΔE = Q · V_nom · (soc_start − soc_end)`` (positive when the battery was depleted) is added to
  the fuel as ``ΔE / (η · LHV)``. A run ending above its start SoC is credited the same way.

The paper's code is the counter-example here: 42600 written inline and battery power divided by
it with no efficiency at all (η = 1). ``RewardConfig(elec_equiv_efficiency=1.0)`` reproduces that.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from hev_sim.model.params import prius
from hev_sim.units import (FUEL_DENSITY_G_PER_L, FUEL_LHV_J_PER_G, JOULES_PER_AMPERE_HOUR_VOLT,
                           METRES_PER_100KM)

FUEL_TO_BATTERY_EFFICIENCY = 0.33
"""η: battery ↔ fuel energy equivalence, ≈ engine best 0.37 × MG1 peak 0.90 (see module doc)."""


def fuel_g_to_l(fuel_g):
    """Fuel mass (g) → volume (L), vectorised."""
    return np.asarray(fuel_g, dtype=np.float64) / FUEL_DENSITY_G_PER_L


def fuel_l_per_100km(fuel_g, distance_m):
    """Fuel consumption in L/100 km from fuel mass (g) and distance (m), vectorised.

    Raises:
        ValueError: if any distance is not positive.
    """
    d = np.asarray(distance_m, dtype=np.float64)
    if np.any(~(d > 0)):
        raise ValueError(f"distance_m must be > 0 to express fuel per 100 km, got {distance_m}")
    return fuel_g_to_l(fuel_g) / (d / METRES_PER_100KM)


def battery_energy_to_fuel_g(energy_j, efficiency: float = FUEL_TO_BATTERY_EFFICIENCY):
    """Fuel-equivalent grams of battery energy (J, positive = taken out of the pack).

    ``energy_j / (efficiency · LHV)``; signed, so charging energy (negative) is a fuel credit.
    """
    if not 0.0 < efficiency <= 1.0:
        raise ValueError(f"efficiency must be in (0, 1], got {efficiency}")
    return np.asarray(energy_j, dtype=np.float64) / (efficiency * FUEL_LHV_J_PER_G)


def _battery_attr(battery_params: Any, name: str) -> float:
    if not hasattr(battery_params, name):
        raise ValueError(f"battery_params {type(battery_params).__name__} has no '{name}' field "
                         f"(hev_sim.model.battery.BatteryParams has it); pass capacity_ah= and "
                         f"voltage_nom_v= explicitly")
    return float(getattr(battery_params, name))


def battery_capacity(battery_params: Any = None, capacity_ah: float | None = None,
                     voltage_nom_v: float | None = None) -> tuple[float, float]:
    """(capacity A·h, nominal voltage V) from explicit values or a battery params object.

    Defaults to ``hev_sim.model.params.prius().battery`` when neither is given.
    """
    if capacity_ah is None or voltage_nom_v is None:
        if battery_params is None:
            battery_params = prius().battery
        if capacity_ah is None:
            capacity_ah = _battery_attr(battery_params, "capacity_ah")
        if voltage_nom_v is None:
            voltage_nom_v = _battery_attr(battery_params, "voltage_nom_v")
    if not (capacity_ah > 0 and voltage_nom_v > 0):
        raise ValueError(f"capacity_ah and voltage_nom_v must be > 0, "
                         f"got {capacity_ah}, {voltage_nom_v}")
    return float(capacity_ah), float(voltage_nom_v)


def soc_energy_j(soc_start, soc_end, capacity_ah: float, voltage_nom_v: float):
    """Stored energy taken out of the pack, Q·V_nom·(soc_start − soc_end), J (+ = depleted)."""
    dsoc = np.asarray(soc_start, dtype=np.float64) - np.asarray(soc_end, dtype=np.float64)
    return dsoc * capacity_ah * voltage_nom_v * JOULES_PER_AMPERE_HOUR_VOLT


def soc_corrected_fuel_g(fuel_g, soc_start, soc_end, battery_params: Any = None, *,
                         capacity_ah: float | None = None, voltage_nom_v: float | None = None,
                         efficiency: float = FUEL_TO_BATTERY_EFFICIENCY):
    """Fuel (g) corrected to zero net SoC change, vectorised.

    Args:
        fuel_g: fuel burnt, g.
        soc_start, soc_end: SoC (0–1) at the start and end of the run.
        battery_params: object with the pack capacity (A·h) and nominal voltage (V) fields
            (default: the Prius pack of ``hev_sim.model.params.prius()``).
        capacity_ah, voltage_nom_v: explicit values overriding ``battery_params``.
        efficiency: fuel → battery equivalence efficiency η.

    Returns:
        ``fuel_g + Q·V_nom·(soc_start − soc_end) / (η · LHV)``, g (may be < fuel_g when the run
        ends above its start SoC).
    """
    q_ah, v_nom = battery_capacity(battery_params, capacity_ah, voltage_nom_v)
    energy = soc_energy_j(soc_start, soc_end, q_ah, v_nom)
    return np.asarray(fuel_g, dtype=np.float64) + battery_energy_to_fuel_g(energy, efficiency)


def soc_corrected_l_per_100km(fuel_g, soc_start, soc_end, distance_m, battery_params: Any = None,
                              **kwargs):
    """SoC-corrected fuel consumption, L/100 km (see :func:`soc_corrected_fuel_g`)."""
    return fuel_l_per_100km(soc_corrected_fuel_g(fuel_g, soc_start, soc_end, battery_params,
                                                 **kwargs), distance_m)


def pct_of_dp(policy_l_per_100km: float, dp_l_per_100km: float) -> float:
    """DP fuel economy as a percentage of the policy's: 100 · DP L/100 km / policy L/100 km.

    100 % = as good as DP; lower = worse. NaN when either value is not positive and finite.
    """
    if not (math.isfinite(policy_l_per_100km) and math.isfinite(dp_l_per_100km)) or policy_l_per_100km <= 0:
        return math.nan
    return 100.0 * dp_l_per_100km / policy_l_per_100km
