"""Checks a loaded speed trace must pass: a clean time grid, and speeds a road vehicle can drive.

Two stages, both raising :class:`CycleError` with the problem and the likely fix:

* :func:`to_grid` — finite numbers, speeds ≥ 0, strictly increasing time (no duplicates), the
  duration cap, and a uniform step. A non-uniform trace (gaps, jitter, another rate than asked)
  is resampled only when ``resample`` names a method (:data:`RESAMPLE_METHODS`); a gap longer than
  ``CycleLimits.max_gap_s`` is refused even then.
* :func:`check_plausible` — top speed, acceleration, specific power and "too gentle" tests that
  catch a wrong speed unit; when another unit would make the trace plausible the message says
  which (``looks like km/h declared as m/s: top speed 328 km/h; pass speed_unit='km/h'``).

``force=True`` skips the plausibility stage (an odd but real trace); the grid checks and the caps
always apply. The limits are the fields of :class:`CycleLimits`, each overridable.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from hev_msgs_py.bounds import check_positive
from hev_sim.cycles.cycle import MAX_PLAUSIBLE_ACCEL_MPS2, CycleError
from hev_sim.units import KMH_PER_MPS
from hev_sim.cycles.columns import SPEED_UNITS

RESAMPLE_METHODS = ("linear", "previous")
"""Resampling methods: linear interpolation, or zero-order hold of the previous sample."""
UNIFORM_STEP_RTOL = 1e-3
"""Steps within this fraction of the median step count as one uniform step (float rounding)."""


@dataclass(frozen=True)
class CycleLimits:
    """Caps and plausibility limits applied to every loaded cycle file (all overridable)."""

    max_speed_kmh: float = 200.0
    """Top speed above which a trace is not a road vehicle's, km/h."""
    max_abs_accel_mps2: float = MAX_PLAUSIBLE_ACCEL_MPS2
    """|acceleration| limit between samples: dry-road friction 0.8·g ≈ 7.85 m/s²."""
    max_accel_mps2: float = 5.0
    """Positive acceleration limit, m/s² (0–100 km/h in 5.6 s: beyond ordinary road cars)."""
    max_specific_power_w_kg: float = 100.0
    """Limit on max(a·v) over the trace, W/kg (a 100 kW car of 1 t; the Prius has ≈ 69)."""
    gentle_top_speed_kmh: float = 40.0
    """A trace this slow at the top …, km/h."""
    gentle_accel_mps2: float = 0.5
    """… whose |acceleration| never reaches this, m/s², looks like m/s declared as km/h."""
    gentle_specific_power_w_kg: float = 4.0
    """… or whose max(a·v) stays below this, W/kg (every built-in and reference cycle reaches
    ≥ 6.3; declared in km/h, each of them as m/s stays ≤ 3.6)."""
    max_duration_s: float = 86400.0
    """Longest accepted trace (24 h), s; checked before any array is allocated."""
    max_samples: int = 2_000_000
    """Most samples read from a file or made by resampling (1 Hz for 23 days)."""
    max_file_bytes: int = 64 * 2**20
    """Largest accepted cycle file, bytes (64 MiB; a 24 h 10 Hz CSV is ≈ 17 MB)."""
    max_gap_s: float = 60.0
    """Longest time step bridged by resampling, s (longer gaps are refused)."""

    @classmethod
    def with_overrides(cls, **kw) -> "CycleLimits":
        """Defaults with ``kw`` replaced; unknown names raise :class:`CycleError`."""
        names = {f.name for f in fields(cls)}
        bad = sorted(set(kw) - names)
        if bad:
            raise CycleError(f"unknown cycle limit(s) {bad}; known: {sorted(names)}")
        return cls(**{k: type(getattr(cls(), k))(v) for k, v in kw.items()})


DEFAULT_LIMITS = CycleLimits()
"""The documented defaults."""


def _finite_and_positive(name: str, t: np.ndarray, v: np.ndarray) -> None:
    for label, arr in (("time", t), ("speed", v)):
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.argmax(bad))
            raise CycleError(f"{name}: {label} is {arr[k]} at sample {k}; fill or remove that "
                             f"row (NaN/inf are not speeds)")
    if np.any(v < 0):
        k = int(np.argmax(v < 0))
        raise CycleError(f"{name}: negative speed {v[k]:g} at sample {k} (t = {t[k]:g} s); "
                         f"speeds must be ≥ 0 (a reversing trace is not a driving cycle)")


def _monotone(name: str, t: np.ndarray) -> np.ndarray:
    steps = np.diff(t)
    if np.any(steps == 0):
        k = int(np.argmax(steps == 0))
        raise CycleError(f"{name}: duplicated time {t[k]:g} s at samples {k} and {k + 1}; "
                         f"drop the duplicate rows")
    if np.any(steps < 0):
        k = int(np.argmax(steps < 0))
        raise CycleError(f"{name}: time goes backwards at sample {k + 1} ({t[k]:g} → "
                         f"{t[k + 1]:g} s); sort the rows by time")
    return steps


def _check_duration(name: str, duration_s: float, dt_s: float, limits: CycleLimits) -> int:
    if duration_s > limits.max_duration_s:
        raise CycleError(f"{name}: duration {duration_s:.6g} s exceeds the cap "
                         f"max_duration_s = {limits.max_duration_s:g} s; check the time unit, or "
                         f"raise the cap (max_duration_s=…)")
    n = int(np.floor(duration_s / dt_s + 1e-9))
    if n + 1 > limits.max_samples:
        raise CycleError(f"{name}: {duration_s:g} s at dt_s = {dt_s:g} s makes {n + 1} samples, "
                         f"over the cap max_samples = {limits.max_samples}; use a larger dt_s or "
                         f"raise the cap")
    if n < 1:
        raise CycleError(f"{name}: duration {duration_s:g} s is shorter than one step "
                         f"dt_s = {dt_s:g} s")
    return n


def to_grid(name: str, time_s, speed_mps, *, dt_s: float | None = None,
            resample: str | None = None, limits: CycleLimits = DEFAULT_LIMITS
            ) -> tuple[float, np.ndarray]:
    """Validate samples and return ``(dt_s, trace)`` on the uniform grid ``k·dt_s`` from t = 0.

    Args:
        name: what to call the trace in messages (e.g. ``"cycle file trip.csv"``).
        time_s: sample times, s. speed_mps: speeds, m/s (same length, ≥ 2).
        dt_s: wanted step, s; None = the samples' own (uniform) step.
        resample: None (the samples must already lie on the grid) or a :data:`RESAMPLE_METHODS`.
        limits: caps (duration, samples, gap).

    Raises:
        CycleError: NaN/inf, negative speed, duplicated or backwards time, over a cap, a
            non-uniform step or another step than ``dt_s`` without ``resample``, a gap over
            ``max_gap_s``.
    """
    t = np.asarray(time_s, dtype=np.float64).ravel()
    v = np.asarray(speed_mps, dtype=np.float64).ravel()
    if t.size != v.size or t.size < 2:
        raise CycleError(f"{name}: need ≥ 2 (time, speed) samples, got {t.size} times and "
                         f"{v.size} speeds")
    _finite_and_positive(name, t, v)
    steps = _monotone(name, t)
    t = t - t[0]
    median = float(np.median(steps))
    uniform = bool(np.all(np.abs(steps - median) <= UNIFORM_STEP_RTOL * median))
    own_dt = float(t[-1] / (t.size - 1)) if uniform else median
    want = own_dt if dt_s is None else float(dt_s)
    check_positive(f"{name}: dt_s", want, CycleError, unit="s")
    on_grid = uniform and abs(own_dt - want) <= UNIFORM_STEP_RTOL * want
    n = _check_duration(name, float(t[-1]), want, limits)
    if on_grid:
        return want, v
    if resample is None and uniform:
        raise CycleError(f"{name}: it is sampled every {own_dt:g} s, but a uniform step of "
                         f"{want:g} s is wanted; pass resample='linear' (or 'previous') to "
                         f"resample it, or dt_s={own_dt:g}")
    if resample is None:
        k = int(np.argmax(np.abs(steps - median)))
        raise CycleError(f"{name}: its step varies from {steps.min():g} to {steps.max():g} s "
                         f"(largest at t = {t[k]:g} s); pass resample='linear' (or 'previous') "
                         f"to put it on a {want:g} s grid")
    if resample not in RESAMPLE_METHODS:
        raise CycleError(f"{name}: unknown resample method {resample!r}; use one of "
                         f"{list(RESAMPLE_METHODS)}")
    if steps.max() > limits.max_gap_s:
        k = int(np.argmax(steps))
        raise CycleError(f"{name}: a gap of {steps[k]:g} s at t = {t[k]:g} s is longer than "
                         f"max_gap_s = {limits.max_gap_s:g} s; resampling would invent that "
                         f"stretch — fill the gap in the file, split it into trips, or raise "
                         f"max_gap_s")
    grid = np.arange(n + 1) * want
    if resample == "linear":
        return want, np.interp(grid, t, v)
    idx = np.searchsorted(t, grid + 1e-9 * want, side="right") - 1
    return want, v[np.clip(idx, 0, v.size - 1)]


def trace_stats(trace_mps: np.ndarray, dt_s: float) -> dict[str, float]:
    """Top speed (km/h), mean speed (km/h), max accel/decel (m/s²), max a·v (W/kg) of a trace."""
    v = np.asarray(trace_mps, dtype=np.float64)
    with np.errstate(over="ignore"):          # a 1e300 m/s trace: inf figures, refused as such
        a = np.diff(v) / dt_s
        vm = 0.5 * (v[1:] + v[:-1])
        power = float((a * vm).max(initial=0.0))
    return {"top_kmh": float(v.max() * KMH_PER_MPS), "mean_kmh": float(vm.mean() * KMH_PER_MPS),
            "max_accel_mps2": float(a.max(initial=0.0)), "max_decel_mps2": float(-a.min(initial=0.0)),
            "max_specific_power_w_kg": power}


def _problems(stats: dict[str, float], limits: CycleLimits) -> list[str]:
    out = []
    if stats["top_kmh"] > limits.max_speed_kmh:
        out.append(f"top speed {stats['top_kmh']:.4g} km/h (limit {limits.max_speed_kmh:g})")
    if max(stats["max_accel_mps2"], stats["max_decel_mps2"]) > limits.max_abs_accel_mps2:
        out.append(f"|acceleration| up to {max(stats['max_accel_mps2'], stats['max_decel_mps2']):.3g}"
                   f" m/s² (friction limit {limits.max_abs_accel_mps2:.3g})")
    elif stats["max_accel_mps2"] > limits.max_accel_mps2:
        out.append(f"acceleration up to {stats['max_accel_mps2']:.3g} m/s² (limit "
                   f"{limits.max_accel_mps2:g})")
    if stats["max_specific_power_w_kg"] > limits.max_specific_power_w_kg:
        out.append(f"specific power a·v up to {stats['max_specific_power_w_kg']:.4g} W/kg "
                   f"(limit {limits.max_specific_power_w_kg:g})")
    return out


def _gentle(stats: dict[str, float], limits: CycleLimits) -> bool:
    """Slow at the top and either barely accelerating or never needing power: m/s as km/h?"""
    return (0 < stats["top_kmh"] < limits.gentle_top_speed_kmh
            and (max(stats["max_accel_mps2"], stats["max_decel_mps2"]) < limits.gentle_accel_mps2
                 or stats["max_specific_power_w_kg"] < limits.gentle_specific_power_w_kg))


def _gentle_text(stats: dict[str, float], limits: CycleLimits) -> str:
    a_max = max(stats["max_accel_mps2"], stats["max_decel_mps2"])
    if a_max < limits.gentle_accel_mps2:
        what = (f"|acceleration| never above {limits.gentle_accel_mps2:g} m/s² (road cycles "
                f"reach ≥ 1 m/s²)")
    else:
        what = (f"a·v never above {stats['max_specific_power_w_kg']:.2g} W/kg (road cycles reach "
                f"≥ 6 W/kg)")
    return f"top speed {stats['top_kmh']:.3g} km/h and {what}"


def plausible_units(raw_speed: np.ndarray, dt_s: float,
                    limits: CycleLimits = DEFAULT_LIMITS) -> list[str]:
    """The speed units in which raw file values ``raw_speed`` would be a plausible trace."""
    raw = np.asarray(raw_speed, dtype=np.float64)
    out = []
    for unit, factor in SPEED_UNITS.items():
        s = trace_stats(raw * factor, dt_s)
        if not _problems(s, limits) and not _gentle(s, limits):
            out.append(unit)
    return out


def check_plausible(name: str, trace_mps: np.ndarray, dt_s: float, declared_unit: str | None,
                    limits: CycleLimits = DEFAULT_LIMITS) -> None:
    """Raise :class:`CycleError` if the trace is not one a road vehicle can drive.

    Args:
        name: what to call the trace in messages.
        trace_mps: speed samples on a uniform grid, m/s. dt_s: the grid step, s.
        declared_unit: the unit the file's speeds were read in (for the "looks like" guess).
        limits: the limits (see :class:`CycleLimits`).
    """
    s = trace_stats(trace_mps, dt_s)
    problems = _problems(s, limits)
    gentle = not problems and _gentle(s, limits)
    if not problems and not gentle:
        return
    declared = declared_unit if declared_unit in SPEED_UNITS else "m/s"
    raw = np.asarray(trace_mps) / SPEED_UNITS[declared]
    alts = [u for u in plausible_units(raw, dt_s, limits) if u != declared]
    if gentle:
        if not alts:
            return
        problems = [_gentle_text(s, limits)]
    summary = "; ".join(problems) + f"; mean speed {s['mean_kmh']:.4g} km/h"
    if alts:
        fix = (f"looks like {' or '.join(alts)} declared as {declared}: pass "
               + " or ".join(f"speed_unit='{u}'" for u in alts)
               + (" (whichever the source used)" if len(alts) > 1 else "")
               + " (or force=True if the trace is real)")
    else:
        fix = ("no speed unit makes it plausible; check the speed column (or force=True if the "
               "trace is real)")
    raise CycleError(f"{name}: implausible for a road vehicle: {summary}; {fix}")
