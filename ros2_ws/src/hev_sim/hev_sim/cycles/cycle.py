"""Driving cycles: the :class:`Cycle` container and the (time, speed) resampler.

A cycle is a speed trace sampled every ``dt_s`` seconds, ``v_0 … v_N`` (``N + 1`` samples,
duration ``N·dt_s``). The simulator steps it ``N`` times; step ``k`` covers
``[t_k, t_k + dt_s]`` and uses

* ``speed_mps[k] = (v_k + v_{k+1}) / 2`` — the mean speed over the step, and
* ``accel_mps2[k] = (v_{k+1} − v_k) / dt_s`` — the constant acceleration over the step.

This mid-step (trapezoidal) convention, the one backward-facing simulators such as ADVISOR use
(Wipke, Cuddy & Burch, IEEE Trans. Veh. Technol. 48(6), 1999), makes the step model exact for a
piecewise-linear trace: ``Σ speed_mps·dt_s`` is the trace's distance and
``Σ m·accel_mps2·speed_mps·dt_s`` is its kinetic-energy change. Every user — env, evaluation,
DP, the ROS nodes — takes ``speed_mps[k]`` and ``accel_mps2[k]`` for step ``k`` from here; nobody
differentiates a trace again. The published samples stay available as ``trace_speed_mps``.

Names (case-insensitive): NEDC, ECE15, EUDC, UDDS, FTP75, HWFET, US06, WLTC3b — see
``docs/cycles.md`` for provenance. Named sets (:func:`cycle_set`) are ordered tuples, never
file-system order.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hev_msgs_py.bounds import check_positive
from hev_sim.errors import HevSimError
from hev_sim.units import STANDARD_GRAVITY_MPS2

TYRE_ROAD_FRICTION = 0.8
"""Dry-asphalt peak tyre-road friction coefficient (Wong, Theory of Ground Vehicles, Table 1.3)."""
MAX_PLAUSIBLE_ACCEL_MPS2 = TYRE_ROAD_FRICTION * STANDARD_GRAVITY_MPS2
"""|acceleration| above this (≈ 7.8 m/s², friction-limited) marks a trace as implausible."""


class CycleError(HevSimError):
    """A cycle file or trace is invalid; the message names the problem and the fix."""


def printable_text(text: str) -> str:
    """``text`` safe to print, log, plot and encode as UTF-8, readable and reversible by eye.

    A file name that is not UTF-8 reaches Python as lone surrogates (``b"\\xff.csv"`` →
    ``"\\udcff.csv"``), which crash ``print``, ROS logging and matplotlib: its bytes are written
    as ``\\xff`` escapes instead; other lone surrogates and control characters become their
    ``\\u…``/``\\n`` escapes. Printable text is returned unchanged.
    """
    text = str(text)
    if text.isprintable():
        try:
            text.encode("utf-8")
            return text
        except UnicodeEncodeError:
            pass
    try:
        text = text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:
        text = text.encode("utf-8", "backslashreplace").decode("utf-8")
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Cycle:
    """A driving cycle resampled to a fixed step (arrays are read-only)."""

    name: str
    """Cycle name, e.g. ``"UDDS"``; made printable (:func:`printable_text`) on construction."""
    dt_s: float
    """Step length in s."""
    trace_speed_mps: np.ndarray
    """The N + 1 speed samples v_0 … v_N (m/s) at t = k·dt_s."""
    source: str = ""
    """Where the trace comes from (one line)."""
    speed_mps: np.ndarray = field(init=False, repr=False)
    """(N,) mean speed over step k, (v_k + v_{k+1})/2, m/s."""
    accel_mps2: np.ndarray = field(init=False, repr=False)
    """(N,) acceleration over step k, (v_{k+1} − v_k)/dt_s, m/s²."""
    time_s: np.ndarray = field(init=False, repr=False)
    """(N,) start time of step k, k·dt_s, s."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", printable_text(self.name))     # one safe name for all
        object.__setattr__(self, "source", printable_text(self.source))
        v = _frozen(self.trace_speed_mps)
        if v.ndim != 1 or v.size < 2:
            raise CycleError(f"cycle {self.name!r}: trace_speed_mps needs ≥ 2 samples, "
                             f"got shape {v.shape}")
        check_positive(f"cycle {self.name!r}: dt_s", self.dt_s, CycleError, unit="s")
        if not np.all(np.isfinite(v)):
            raise CycleError(f"cycle {self.name!r}: trace_speed_mps contains NaN/inf")
        if np.any(v < 0):
            raise CycleError(f"cycle {self.name!r}: negative speed at sample {int(np.argmax(v < 0))}")
        object.__setattr__(self, "trace_speed_mps", v)
        object.__setattr__(self, "speed_mps", _frozen(0.5 * (v[1:] + v[:-1])))
        object.__setattr__(self, "accel_mps2", _frozen(np.diff(v) / self.dt_s))
        object.__setattr__(self, "time_s", _frozen(np.arange(v.size - 1) * self.dt_s))

    @property
    def n_steps(self) -> int:
        """Number of simulation steps N."""
        return int(self.speed_mps.size)

    @property
    def trace_time_s(self) -> np.ndarray:
        """(N + 1,) sample times k·dt_s, s."""
        return np.arange(self.trace_speed_mps.size) * self.dt_s

    @property
    def duration_s(self) -> float:
        """N·dt_s, s."""
        return self.n_steps * self.dt_s

    @property
    def distance_m(self) -> float:
        """Distance driven, Σ speed_mps·dt_s (the trapezoidal integral of the trace), m."""
        return float(np.sum(self.speed_mps) * self.dt_s)

    @property
    def max_speed_mps(self) -> float:
        """Highest sample of the trace, m/s."""
        return float(np.max(self.trace_speed_mps))

    def __repr__(self) -> str:
        return (f"Cycle({self.name!r}, n_steps={self.n_steps}, dt_s={self.dt_s}, "
                f"distance_m={self.distance_m:.1f}, max_speed_mps={self.max_speed_mps:.2f})")


def cycle_from_samples(name: str, time_s, speed_mps, dt_s: float = 1.0, source: str = "",
                       max_abs_accel_mps2: float = MAX_PLAUSIBLE_ACCEL_MPS2) -> Cycle:
    """Validate a (time, speed) trace and resample it linearly to a ``dt_s`` grid from t = 0.

    Args:
        name: cycle name.
        time_s: sample times, s, strictly increasing (shifted so the first is 0).
        speed_mps: speeds, m/s, ≥ 0.
        dt_s: step of the resampled grid, s.
        source: provenance line stored on the cycle.
        max_abs_accel_mps2: largest plausible |acceleration| between samples, m/s².

    Raises:
        CycleError: for NaN, negative speed, non-monotone time, too few samples, or an
            implausible acceleration (the message gives the time and the value).
    """
    t = np.asarray(time_s, dtype=np.float64).ravel()
    v = np.asarray(speed_mps, dtype=np.float64).ravel()
    if t.size != v.size or t.size < 2:
        raise CycleError(f"cycle {name!r}: need ≥ 2 (time, speed) samples of equal length, "
                         f"got {t.size} times and {v.size} speeds")
    for label, arr in (("time", t), ("speed", v)):
        bad = ~np.isfinite(arr)
        if bad.any():
            raise CycleError(f"cycle {name!r}: {label} is NaN/inf at row {int(np.argmax(bad))}; "
                             f"fill or remove that row")
    if np.any(v < 0):
        k = int(np.argmax(v < 0))
        raise CycleError(f"cycle {name!r}: negative speed {v[k]} at t = {t[k]} s; speeds must be ≥ 0")
    dts = np.diff(t)
    if np.any(dts <= 0):
        k = int(np.argmax(dts <= 0))
        raise CycleError(f"cycle {name!r}: time is not strictly increasing at row {k + 1} "
                         f"({t[k]} → {t[k + 1]} s); sort the rows and drop duplicates")
    acc = np.diff(v) / dts
    if np.any(np.abs(acc) > max_abs_accel_mps2):
        k = int(np.argmax(np.abs(acc) > max_abs_accel_mps2))
        raise CycleError(f"cycle {name!r}: implausible acceleration {acc[k]:.2f} m/s² at t = {t[k]} s "
                         f"(limit ±{max_abs_accel_mps2:.2f}); check the speed unit")
    t = t - t[0]
    n = int(np.floor(t[-1] / dt_s + 1e-9))
    if n < 1:
        raise CycleError(f"cycle {name!r}: duration {t[-1]} s is shorter than one step dt_s = {dt_s}")
    grid = np.arange(n + 1) * dt_s
    return Cycle(name=name, dt_s=float(dt_s), trace_speed_mps=np.interp(grid, t, v), source=source)
