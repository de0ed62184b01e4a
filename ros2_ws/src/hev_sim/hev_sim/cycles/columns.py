"""Units of cycle-file columns: every common spelling of a time or speed unit, and header parsing.

A header cell names a column and, usually, its unit: ``speed_kmh``, ``speed_km/h``,
``Speed (km/h)``, ``speed [m/s]``, ``v_mph``, ``cycMps``, ``Time (s)``, ``t_min``, ``time``.
:func:`parse_header` splits a cell into (role, unit): role ``"time"``, ``"speed"`` or ``None``
(another column), unit a canonical name from :data:`SPEED_UNITS` / :data:`TIME_UNITS` or ``None``
(not declared). Unit names given by flag go through :func:`speed_factor` / :func:`time_factor`,
which accept the same spellings and raise :class:`CycleError` naming the accepted ones.
"""
from __future__ import annotations

import re

from hev_sim.cycles.cycle import CycleError
from hev_sim.units import KMH_PER_MPS, MPH_PER_MPS

SPEED_UNITS: dict[str, float] = {"m/s": 1.0, "km/h": 1.0 / KMH_PER_MPS, "mph": 1.0 / MPH_PER_MPS}
"""Canonical speed unit → factor to m/s."""
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0}
"""Canonical time unit → factor to s."""

_SPEED_ALIASES = {
    "m/s": ("m/s", "mps", "ms-1", "m/sec", "ms^-1", "m*s^-1", "m.s-1", "ms1", "meterspersecond",
            "meter/second", "metres/second", "meters/second"),
    "km/h": ("km/h", "kmh", "kph", "kmph", "km/hr", "kmh-1", "km.h-1", "km*h^-1", "kmhr",
             "kilometersperhour", "kilometresperhour"),
    "mph": ("mph", "mi/h", "mi/hr", "miles/h", "miles/hr", "milesperhour", "mih-1"),
}
_TIME_ALIASES = {
    "s": ("s", "sec", "secs", "second", "seconds"),
    "ms": ("ms", "msec", "millisecond", "milliseconds"),
    "min": ("min", "mins", "minute", "minutes"),
    "h": ("h", "hr", "hrs", "hour", "hours"),
}
SPEED_ALIAS: dict[str, str] = {a: c for c, names in _SPEED_ALIASES.items() for a in names}
"""Every accepted speed-unit spelling (lower case, no spaces) → canonical unit."""
TIME_ALIAS: dict[str, str] = {a: c for c, names in _TIME_ALIASES.items() for a in names}
"""Every accepted time-unit spelling (lower case, no spaces) → canonical unit."""

TIME_NAMES = ("time", "t", "times", "timestamp", "elapsed", "elapsedtime", "zeit", "temps",
              "tiempo", "tempo", "cyc_secs", "secs")
"""Column names (lower case, unit stripped) taken as the time column."""
SPEED_NAMES = ("speed", "v", "vel", "velocity", "vehiclespeed", "vehicle_speed", "spd", "cyc_mps",
               "cyc_mph", "cyc_kmh", "speedvector", "speed_vector", "geschwindigkeit", "vitesse",
               "velocidad", "velocita", "u")
"""Column names (lower case, unit stripped) taken as the speed column."""

_CAMEL = re.compile(r"^(?P<base>[A-Za-z].*?)(?P<unit>[A-Z][a-z0-9]*|[A-Z]{2,})$")
"""camelCase with the unit as the last word: FASTSim's ``cycMps``, ``cycSecs``, ``speedKmh``."""
_BRACKETED = re.compile(r"^(?P<base>.*?)[\s_]*[(\[{](?P<unit>[^)\]}]*)[)\]}]\s*$")
_IN_UNIT = re.compile(r"^(?P<base>.+?)\s+in\s+(?P<unit>\S+)\s*$", re.IGNORECASE)


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text.strip().lower())


def _lookup(unit: str) -> tuple[str | None, str | None]:
    """(role, canonical unit) of a unit spelling, or (None, None)."""
    u = _squash(unit).replace("²", "2").replace("⁻¹", "-1")
    if u in SPEED_ALIAS:
        return "speed", SPEED_ALIAS[u]
    if u in TIME_ALIAS:
        return "time", TIME_ALIAS[u]
    return None, None


def _role_of(base: str) -> str | None:
    b = _squash(base).strip("_-.")
    if b in TIME_NAMES:
        return "time"
    if b in SPEED_NAMES or b.replace("_", "") in SPEED_NAMES:
        return "speed"
    return None


def parse_header(cell: str) -> tuple[str | None, str | None]:
    """(role, canonical unit) of a header cell; either may be None.

    ``"Speed (km/h)"`` → ``("speed", "km/h")``; ``"speed_km/h"`` → ``("speed", "km/h")``;
    ``"v_mph"`` → ``("speed", "mph")``; ``"cycMps"`` → ``("speed", "m/s")``; ``"time"`` →
    ``("time", None)``; ``"mph"`` → ``("speed", "mph")``; ``"soc"`` → ``(None, None)``.
    """
    text = cell.strip().strip('"').strip()
    for pattern in (_BRACKETED, _IN_UNIT):
        m = pattern.match(text)
        if m:
            role, unit = _lookup(m.group("unit"))
            base_role = _role_of(m.group("base"))
            if unit is not None and (base_role in (None, role)):
                return role, unit
            return base_role, None
    role, unit = _lookup(text)
    if unit is not None:
        return role, unit
    fallback = _role_of(text)
    splits = [text.rpartition(sep)[::2] for sep in ("_", " ", "-", ".") if sep in text]
    camel = _CAMEL.match(text)
    if camel:
        splits.append((camel.group("base"), camel.group("unit")))
    for base, tail in splits:                      # (name, unit) candidates, in this order
        role, unit = _lookup(tail)
        base_role = _role_of(base)
        if unit is not None and base_role in (None, role):
            return role, unit
        fallback = fallback or base_role
    return fallback, None


def speed_factor(unit: str) -> tuple[str, float]:
    """(canonical name, factor to m/s) of a speed unit given by flag.

    Raises:
        CycleError: for an unknown spelling (the message lists the accepted units).
    """
    role, canon = _lookup(str(unit))
    if role != "speed":
        raise CycleError(f"unknown speed unit {unit!r}; use one of {sorted(SPEED_UNITS)} "
                         f"(also spelled mps, kmh, kph, mi/h, …)")
    return canon, SPEED_UNITS[canon]


def time_factor(unit: str) -> tuple[str, float]:
    """(canonical name, factor to s) of a time unit given by flag.

    Raises:
        CycleError: for an unknown spelling (the message lists the accepted units).
    """
    role, canon = _lookup(str(unit))
    if role != "time":
        raise CycleError(f"unknown time unit {unit!r}; use one of {sorted(TIME_UNITS)}")
    return canon, TIME_UNITS[canon]


def unit_from_key(key: str) -> str | None:
    """Speed unit implied by a MATLAB variable name (``cyc_mph`` → mph, ``speed_kmh`` → km/h)."""
    role, unit = parse_header(key)
    return unit if role == "speed" else None
