"""The built-in driving-cycle library: how each trace is made (with its source), the names, the sets.

* ECE-15 (urban, 195 s) and EUDC (extra-urban, 400 s) are generated from the operation tables of
  UNECE Regulation No. 83 (rev. 4), Annex 4a, Appendix 1 — Table A4a/App1/1 "Elementary urban
  cycle" and Table A4a/App1/2 "Extra-urban cycle". Each row is (operation, duration s, speed at
  the end of the row km/h); speeds are linear in between (the table's accelerations are those
  slopes to within 0.015 m/s², as its durations are whole seconds). Gear-change rows hold the
  speed, except the 35 → 32 km/h change in the last ECE-15 ramp-down, which the table lists as
  part of the deceleration.
* NEDC = 4 × ECE-15 + EUDC (R83 Annex 4a §2.1: "Part One" urban ×4, then "Part Two"): 1180 s.
* UDDS, HWFET, US06, WLTC class 3b: the regulatory 1 Hz traces shipped in ``cycles/data``
  (from NREL FASTSim 2.1.5, Apache-2.0; see ``cycles/data/NOTICE`` and
  ``scripts/extract_fastsim_cycles.py``).
* FTP-75 per 40 CFR 86.115-78 / 86.130: bag 1 = UDDS 0–505 s (cold transient), bag 2 = UDDS
  505–1369 s (stabilised), then — after a 10-minute hot soak, engine off — bag 3 = UDDS 0–505 s
  again (hot transient). By default the soak is left out (1874 s); ``ftp75(include_soak=True)``
  inserts it as 600 s of standstill (2474 s).
"""
from __future__ import annotations

import os
from functools import lru_cache
from importlib import resources

import numpy as np

from hev_sim.cycles import spec
from hev_sim.cycles.cycle import Cycle, CycleError, cycle_from_samples
from hev_sim.cycles.files import load_cycle_csv
from hev_sim.units import KMH_PER_MPS

R83_DT_S = 1.0
"""Step of the generated R83 traces, s (the table's durations are whole seconds)."""

# (operation, duration_s, speed at the end of the row in km/h) — R83 Annex 4a Table A4a/App1/1.
ECE15_TABLE: tuple[tuple[str, float, float], ...] = (
    ("idle", 11, 0), ("accel 1.04", 4, 15), ("steady", 8, 15), ("decel -0.69", 2, 10),
    ("decel clutch disengaged -0.92", 3, 0), ("idle", 21, 0),
    ("accel 0.83", 5, 15), ("gear change", 2, 15), ("accel 0.94", 5, 32), ("steady", 24, 32),
    ("decel -0.75", 8, 10), ("decel clutch disengaged -0.92", 3, 0), ("idle", 21, 0),
    ("accel 0.83", 5, 15), ("gear change", 2, 15), ("accel 0.62", 9, 35), ("gear change", 2, 35),
    ("accel 0.52", 8, 50), ("steady", 12, 50), ("decel -0.52", 8, 35), ("steady", 13, 35),
    ("gear change (decel)", 2, 32), ("decel -0.86", 7, 10),
    ("decel clutch disengaged -0.92", 3, 0), ("idle", 7, 0),
)
"""Elementary urban cycle (ECE-15), 195 s, ≈ 1.013 km, 50 km/h max."""

# R83 Annex 4a Table A4a/App1/2 (vehicles with a maximum speed above 120 km/h).
EUDC_TABLE: tuple[tuple[str, float, float], ...] = (
    ("idle", 20, 0), ("accel 0.83", 5, 15), ("gear change", 2, 15), ("accel 0.62", 9, 35),
    ("gear change", 2, 35), ("accel 0.52", 8, 50), ("gear change", 2, 50), ("accel 0.43", 13, 70),
    ("steady", 50, 70), ("decel -0.69", 8, 50), ("steady", 69, 50), ("accel 0.43", 13, 70),
    ("steady", 50, 70), ("accel 0.24", 35, 100), ("steady", 30, 100), ("accel 0.28", 20, 120),
    ("steady", 10, 120), ("decel -0.69", 16, 80), ("decel -1.04", 8, 50),
    ("decel clutch disengaged -1.39", 10, 0), ("idle", 20, 0),
)
"""Extra-urban driving cycle (EUDC), 400 s, ≈ 6.955 km, 120 km/h max."""

NEDC_ECE15_REPEATS = 4
"""R83 Annex 4a §2.1: Part One is the elementary urban cycle run four times."""
FTP75_BAG1_END_S = 505
"""End of bag 1 (cold-start transient) within the UDDS, s (40 CFR 86.130-78)."""
FTP75_SOAK_S = 600
"""Hot-soak between bag 2 and bag 3, s (40 CFR 86.130: 10 ± 1 min)."""

R83_SOURCE = "UNECE R83 rev. 4, Annex 4a, Appendix 1 operation tables (generated)"
FASTSIM_SOURCE = "NREL FASTSim 2.1.5 fastsim/resources/cycles/{} (Apache-2.0), see hev_sim/cycles/data/NOTICE"


def trace_from_table(table, dt_s: float = R83_DT_S) -> np.ndarray:
    """Speed samples (m/s) every ``dt_s`` of a piecewise-linear operation table, from 0 km/h at t = 0."""
    knots_t, knots_v = [0.0], [0.0]
    for _, duration_s, speed_end_kmh in table:
        knots_t.append(knots_t[-1] + float(duration_s))
        knots_v.append(float(speed_end_kmh) / KMH_PER_MPS)
    n = int(round(knots_t[-1] / dt_s))
    return np.interp(np.arange(n + 1) * dt_s, knots_t, knots_v)


def _concat(*traces: np.ndarray) -> np.ndarray:
    """Join traces that each start and end at standstill, sharing the joining sample."""
    out = [traces[0]]
    for tr in traces[1:]:
        if out[-1][-1] != tr[0]:
            raise ValueError("traces to join must meet at the same speed")
        out.append(tr[1:])
    return np.concatenate(out)


def ece15() -> Cycle:
    """ECE-15 elementary urban cycle (195 s)."""
    return Cycle("ECE15", R83_DT_S, trace_from_table(ECE15_TABLE), source=R83_SOURCE)


def eudc() -> Cycle:
    """EUDC extra-urban cycle (400 s, 120 km/h max)."""
    return Cycle("EUDC", R83_DT_S, trace_from_table(EUDC_TABLE), source=R83_SOURCE)


def nedc() -> Cycle:
    """NEDC = 4 × ECE-15 + EUDC (1180 s, ≈ 11.01 km)."""
    urban = trace_from_table(ECE15_TABLE)
    trace = _concat(*([urban] * NEDC_ECE15_REPEATS), trace_from_table(EUDC_TABLE))
    return Cycle("NEDC", R83_DT_S, trace, source=R83_SOURCE + ": 4 x ECE-15 + EUDC")


def _packaged(name: str, filename: str) -> Cycle:
    ref = resources.files("hev_sim.cycles").joinpath("data", filename)
    with resources.as_file(ref) as path:
        cyc = load_cycle_csv(path, name=name)
    return Cycle(name, cyc.dt_s, cyc.trace_speed_mps, source=FASTSIM_SOURCE.format(filename))


def udds() -> Cycle:
    """EPA Urban Dynamometer Driving Schedule (1369 s)."""
    return _packaged("UDDS", "udds.csv")


def hwfet() -> Cycle:
    """EPA Highway Fuel Economy Test (765 s)."""
    return _packaged("HWFET", "hwfet.csv")


def us06() -> Cycle:
    """EPA US06 supplemental FTP (600 s)."""
    return _packaged("US06", "us06.csv")


def wltc3b() -> Cycle:
    """WLTC class 3b (1800 s, 131.3 km/h max)."""
    return _packaged("WLTC3b", "wltc_3b.csv")


def ftp75(include_soak: bool = False) -> Cycle:
    """FTP-75 composed from the UDDS per 40 CFR 86 (bag 1 + bag 2 [+ soak] + bag 3).

    Args:
        include_soak: insert the 600 s hot soak (standstill) before bag 3.
    """
    u = udds()
    steps_bag1 = int(round(FTP75_BAG1_END_S / u.dt_s))
    bag3 = u.trace_speed_mps[: steps_bag1 + 1]
    parts = [u.trace_speed_mps]
    if include_soak:
        parts.append(np.zeros(int(round(FTP75_SOAK_S / u.dt_s)) + 1))
    trace = _concat(*parts, bag3)
    name = "FTP75soak" if include_soak else "FTP75"
    return Cycle(name, u.dt_s, trace, source="40 CFR 86.115/86.130 composition of " + u.source)


BUILDERS = {
    "NEDC": nedc, "ECE15": ece15, "EUDC": eudc, "UDDS": udds, "FTP75": ftp75,
    "HWFET": hwfet, "US06": us06, "WLTC3b": wltc3b,
    "FTP75soak": lambda: ftp75(include_soak=True),
}
"""Canonical name → builder, in the library's fixed order."""


def available_cycles() -> tuple[str, ...]:
    """Canonical names of the built-in cycles, in the library's fixed order."""
    return tuple(BUILDERS)


@lru_cache(maxsize=64)
def _cached(canonical: str, dt_s: float) -> Cycle:
    base = BUILDERS[canonical]()
    if dt_s == base.dt_s:
        return base
    return cycle_from_samples(base.name, base.trace_time_s, base.trace_speed_mps, dt_s=dt_s,
                              source=base.source + f" (resampled to {dt_s} s)")


def get_cycle(name: str | os.PathLike, dt_s: float = 1.0) -> Cycle:
    """A built-in cycle by (case-insensitive) name, or a cycle file, at step ``dt_s``.

    A built-in is resampled to ``dt_s``; a file spec (a path, optionally ``?overrides``, see
    :mod:`hev_sim.cycles.spec`) must step ``dt_s`` or ask for ``?resample=linear``.

    Raises:
        CycleError: for an unknown name (the message lists the known ones) or a bad file.
    """
    if not str(name).strip():
        raise CycleError(f"empty cycle name {str(name)!r}; known cycles: "
                         f"{list(available_cycles())}, or a cycle file path")
    if isinstance(name, os.PathLike) or spec.looks_like_path(str(name)):
        return spec.resolve_file(str(name), float(dt_s), available_cycles())
    names = {n.lower().replace("-", "").replace("_", ""): n for n in available_cycles()}
    key = str(name).lower().replace("-", "").replace("_", "")
    if key not in names:
        raise CycleError(f"unknown cycle {name!r}; known cycles: {list(available_cycles())}, "
                         f"or a cycle file path (.csv, .tsv, .txt, .mat, .mcap; see "
                         f"docs/cycles.md)")
    return _cached(names[key], float(dt_s))


def load_cycle(path_or_name: str | os.PathLike, **overrides) -> Cycle:
    """The one front door: a built-in by name, or a file of any accepted form (docs/cycles.md).

    Args:
        path_or_name: built-in name (``dt_s=`` is its only option), or a file path (``.csv``,
            ``.tsv``, ``.txt``, …, ``.mat``, ``.mcap`` or a rosbag2 folder), optionally followed
            by ``?key=value&…`` overrides.
        **overrides: :data:`hev_sim.cycles.spec.OPTIONS` and
            :class:`hev_sim.cycles.checks.CycleLimits` fields; keywords win over the ``?`` part.

    Raises:
        CycleError: unknown name, unreadable or implausible file; the message names the file,
            the problem and the fix.
    """
    if not isinstance(path_or_name, os.PathLike) and not str(path_or_name).strip():
        return get_cycle(str(path_or_name))             # the "empty cycle name" error
    if isinstance(path_or_name, os.PathLike) or spec.looks_like_path(str(path_or_name)):
        return spec.load_file(path_or_name, available_cycles(), **overrides)
    extra = sorted(set(overrides) - {"dt_s"})
    if extra:
        raise CycleError(f"{path_or_name!r} is a built-in cycle; the options {extra} apply to "
                         f"files")
    return get_cycle(str(path_or_name), float(overrides.get("dt_s") or 1.0))


CYCLE_SETS: dict[str, tuple[str, ...]] = {
    "source": ("UDDS", "FTP75", "HWFET", "US06", "WLTC3b"),
    "target": ("NEDC",),
    "all": ("NEDC", "ECE15", "EUDC", "UDDS", "FTP75", "HWFET", "US06", "WLTC3b"),
}
"""Named, ordered cycle sets: the paper's source cycles, its target cycle, and everything."""


def cycle_set(name: str, dt_s: float = 1.0) -> tuple[Cycle, ...]:
    """An ordered tuple of cycles: a set name from :data:`CYCLE_SETS` or comma-separated cycle names,
    set names or file paths (each as :func:`get_cycle` takes it; ``NEDC,source`` is NEDC then the
    source set).

    Raises:
        CycleError: for an unknown set or cycle name.
    """
    key = str(name).strip()
    if key and all(part.strip() for part in key.split(",")):
        members = tuple(m for part in key.split(",")
                        for m in CYCLE_SETS.get(part.strip().lower(), (part.strip(),)))
    else:
        raise CycleError(f"unknown cycle set {name!r}; known sets: {sorted(CYCLE_SETS)} "
                         f"or a comma-separated list of {list(available_cycles())} or file paths")
    out = tuple(get_cycle(m, dt_s) for m in members)
    check_unique_names(zip(members, out))
    return out


def check_unique_names(pairs, strict: bool = False) -> None:
    """Raise :class:`CycleError` if two specs of ``(spec, Cycle)`` pairs give different traces of
    one name (results and tables are keyed by cycle name: they would merge or overwrite);
    ``strict``: any two different specs of one name (a study's rows would count twice)."""
    seen: dict[str, tuple[str, Cycle]] = {}
    for spec_, cyc in pairs:
        other = seen.setdefault(cyc.name, (str(spec_), cyc))
        same = other[1].dt_s == cyc.dt_s and np.array_equal(other[1].trace_speed_mps,
                                                              cyc.trace_speed_mps)
        if other[0] != str(spec_) and (strict or not same):
            raise CycleError(f"{str(spec_)!r} and {other[0]!r} are {'' if same else 'different '}"
                             f"cycles both named {cyc.name!r}; give one another name "
                             f"(FILE?name=…)")


__all__ = ["BUILDERS", "ECE15_TABLE", "EUDC_TABLE", "ece15", "eudc", "nedc", "udds", "hwfet",
           "us06", "wltc3b", "ftp75", "trace_from_table",
           "available_cycles", "get_cycle", "CYCLE_SETS", "cycle_set", "check_unique_names"]
