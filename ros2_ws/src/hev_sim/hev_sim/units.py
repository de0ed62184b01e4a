"""Shared physical constants and unit conversions (a leaf module: it imports nothing from hev_sim).

Every hev_sim subpackage may import from here; nothing here depends on the model, so the
constants can never pull a component module (or an import cycle) in behind them.
"""
from __future__ import annotations

import math

KMH_PER_MPS = 3.6
"""km/h per m/s (exact)."""
MPH_PER_MPS = 3600.0 / 1609.344
"""mile/h per m/s (international mile = 1609.344 m, exact)."""
STANDARD_GRAVITY_MPS2 = 9.80665
"""Standard gravity (CGPM 1901)."""
RPM_TO_RAD_S = math.pi / 30.0
"""Conversion factor rpm → rad/s (2π/60)."""
FUEL_LHV_J_PER_G = 42.6e3
"""Gasoline lower heating value, J/g (ADVISOR 2002 engine data ``fc_fuel_lhv = 42.6*1000``, the
source of the Prius maps; within the 42.6–43.4 MJ/kg range of Heywood, ICE Fundamentals, App. D)."""
FUEL_DENSITY_G_PER_L = 749.0
"""Gasoline density at 15 °C, g/L (ADVISOR 2002 ``fc_fuel_den = 0.749*1000``)."""
JOULES_PER_AMPERE_HOUR_VOLT = 3600.0
"""1 A·h × 1 V = 3600 J."""
METRES_PER_100KM = 1.0e5
"""Metres in 100 km."""
