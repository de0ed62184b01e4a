"""Cycle-file specs: a path with optional ``?key=value&…`` overrides, its options and its name.

The front door is :func:`hev_sim.cycles.library.load_cycle` (``from hev_sim import load_cycle``),
which sends built-in names to the library and file specs here. A spec carries its overrides after
``?`` so that a path carries them wherever a name goes (CLI ``--cycles``, YAML, ROS parameters)::

    load_cycle("NEDC")
    load_cycle("trip.csv")                                   # units from the header
    load_cycle("trip.csv", speed_unit="km/h", resample="linear", dt_s=1.0)
    load_cycle("speeds.mat?key=cyc_mph&sample_dt_s=1")       # the same as keyword overrides
    load_cycle("US06.csv")                                   # named "file:US06", never "US06"

A file's cycle is named after its stem; a stem that is a built-in's name becomes ``file:<stem>``
(``name=`` overrides). The overrides (all optional) are :data:`OPTIONS` plus every
:class:`hev_sim.cycles.checks.CycleLimits` field (``max_speed_kmh=250``, ``max_file_bytes=…``).
"""
from __future__ import annotations

from pathlib import Path
from urllib.parse import parse_qsl

from hev_msgs_py.config import parse_bool
from hev_sim.cycles.cycle import Cycle, CycleError
from hev_sim.cycles.checks import RESAMPLE_METHODS, CycleLimits, to_grid
from hev_sim.cycles.files import FILE_SUFFIXES, load_cycle_file

OPTIONS: dict[str, str] = {
    "name": "cycle name (default: the file stem, file:<stem> if that is a built-in's name)",
    "dt_s": "wanted step, s (default: the file's own); also the sample step of speed-only data",
    "sample_dt_s": "sample step of a speed-only trace (no time column), s",
    "speed_unit": "m/s | km/h | mph (and spellings mps, kmh, kph, mi/h …); overrides the header",
    "time_unit": "s | ms | min | h; overrides the header (a time column without unit is in s)",
    "time_column": "time column: header name or 0-based index",
    "speed_column": "speed column: header name or 0-based index",
    "key": ".mat variable holding the speed (or [time, speed]) array",
    "topic": "bag topic (TwistStamped, m/s) holding the speed; default cycle/speed_ref",
    "resample": "put a non-uniform or other-rate trace on the dt_s grid: linear | previous",
    "force": "skip the plausibility checks (an odd but real trace); caps still apply",
}
"""Keyword overrides of :func:`load_cycle` (besides the CycleLimits fields)."""
_FLOATS = ("dt_s", "sample_dt_s")


def split_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``"trip.csv?speed_unit=km/h&force=1"`` → (``"trip.csv"``, {speed_unit: km/h, force: 1})."""
    text = str(spec).strip()
    if "?" not in text:
        return text, {}
    base, _, query = text.partition("?")
    pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=False)
    if not pairs and query:
        raise CycleError(f"cycle spec {spec!r}: cannot read the overrides after '?'; write "
                         f"FILE?key=value&key=value")
    return base, dict(pairs)


def looks_like_path(spec: str) -> bool:
    """True if ``spec`` names a file rather than a built-in: a known suffix, a separator, or '?'."""
    base, _ = split_spec(spec)
    p = Path(base)
    return ("?" in str(spec) or "/" in base or "\\" in base or p.suffix.lower() in FILE_SUFFIXES
            or p.exists())


def _key(name: str) -> str:
    return name.lower().replace("-", "").replace("_", "")


def file_cycle_name(path: str | Path, reserved: tuple[str, ...] = ()) -> str:
    """The default name of a file's cycle: its stem, or ``file:<stem>`` if that is in ``reserved``
    (the built-in names, compared as the library does: case-, ``-``- and ``_``-blind)."""
    p = Path(path)
    stem = p.name if p.is_dir() else p.stem
    return f"file:{stem}" if _key(stem) in {_key(r) for r in reserved} else stem


def _check_own_name(spec, name, reserved: tuple[str, ...]) -> None:
    """Refuse a ``name=`` that is a built-in's (compared as the library does): results, tables and
    reports key rows by cycle name, so the file's figures would be printed as the built-in's."""
    clash = next((r for r in reserved if name and _key(str(name)) == _key(r)), None)
    if clash is not None:
        raise CycleError(f"cycle spec {str(spec)!r}: name={name!r} is the built-in cycle "
                         f"{clash!r}; a file's cycle may not take a built-in's name (its results "
                         f"would be labelled {clash}); choose another, e.g. name=my_{clash}")


def _typed(opts: dict) -> dict:
    out = dict(opts)
    for k in _FLOATS:
        if isinstance(out.get(k), str):
            try:
                out[k] = float(out[k])
            except ValueError:
                raise CycleError(f"{k}={out[k]!r} is not a number of seconds") from None
    if isinstance(out.get("force"), str):
        try:
            out["force"] = parse_bool(out["force"], "force=")
        except ValueError as exc:
            raise CycleError(f"cycle option {exc}") from None
    for k in ("time_column", "speed_column"):
        if isinstance(out.get(k), str) and out[k].isdigit():
            out[k] = int(out[k])
    return out


def _split_limits(opts: dict) -> tuple[dict, CycleLimits]:
    from dataclasses import fields
    names = {f.name for f in fields(CycleLimits)}
    lim = {k: opts.pop(k) for k in list(opts) if k in names}
    unknown = sorted(set(opts) - set(OPTIONS))
    if unknown:
        raise CycleError(f"unknown cycle option(s) {unknown}; known: {sorted(OPTIONS)} and the "
                         f"limits {sorted(names)}")
    try:
        return opts, CycleLimits.with_overrides(**lim)
    except (TypeError, ValueError) as exc:
        raise CycleError(f"bad cycle limit in {lim}: {exc}") from None


def load_file(spec: str | Path, reserved: tuple[str, ...] = (), **overrides) -> Cycle:
    """A cycle from a file spec (path, optionally ``?overrides``); keywords win over the ``?`` part.

    Args:
        spec: ``.csv``/``.tsv``/``.txt``/… , ``.mat``, ``.mcap`` or a rosbag2 folder, with
            optional ``?key=value&…``.
        reserved: names a file's cycle must not take (the built-ins'); see :func:`file_cycle_name`.
        **overrides: :data:`OPTIONS` and :class:`CycleLimits` fields.

    Raises:
        CycleError: unreadable or implausible file; the message names the file, the problem and
            the fix.
    """
    base, query = split_spec(str(spec))
    if not base:
        raise CycleError(f"empty cycle file spec {str(spec)!r}; give a cycle name or a file path")
    if query and _key(base) in {_key(r) for r in reserved} and not Path(base).exists():
        raise CycleError(f"{base!r} is a built-in cycle; the options {sorted(query)} after '?' "
                         f"apply to cycle files")
    opts = _typed({**query, **overrides})
    name = opts.pop("name", None)
    _check_own_name(spec, name, reserved)
    name = name or file_cycle_name(base, reserved)
    opts, limits = _split_limits(opts)
    if opts.get("resample") is not None and opts["resample"] not in RESAMPLE_METHODS:
        raise CycleError(f"unknown resample method {opts['resample']!r}; use one of "
                         f"{list(RESAMPLE_METHODS)}")
    return load_cycle_file(base, name, limits=limits, **opts)


def resolve_file(spec: str, dt_s: float = 1.0, reserved: tuple[str, ...] = ()) -> Cycle:
    """What ``get_cycle`` does for a file spec: load it and check it steps ``dt_s``.

    A file on another grid is resampled only if its spec asks (``?resample=linear``).
    """
    base, query = split_spec(spec)
    cyc = load_file(spec, reserved)
    if abs(cyc.dt_s - dt_s) <= 1e-9 * dt_s:
        return cyc
    method = query.get("resample")
    if method is None:
        raise CycleError(f"cycle {spec!r} steps {cyc.dt_s:g} s but {dt_s:g} s is wanted; add "
                         f"?resample=linear to the path (e.g. {base}?resample=linear)")
    step, trace = to_grid(f"cycle {spec!r}", cyc.trace_time_s, cyc.trace_speed_mps, dt_s=dt_s,
                          resample=method)
    return Cycle(cyc.name, step, trace, source=cyc.source + f" (resampled {method} to {dt_s} s)")
