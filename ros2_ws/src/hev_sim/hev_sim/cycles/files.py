"""Cycle files: text (CSV/TSV/…), MATLAB ``.mat`` and MCAP bags, read into a checked :class:`Cycle`.

:func:`load_cycle_file` dispatches on the suffix (``.mat``; ``.mcap`` or a rosbag2 folder; anything
else is read as delimited text, see :mod:`hev_sim.cycles.text`), finds the time and speed columns
and their units, puts the samples on a uniform grid (:func:`hev_sim.cycles.checks.to_grid`) and
checks the result is drivable (:func:`hev_sim.cycles.checks.check_plausible`). Every error is a
:class:`CycleError` that names the file, the problem and the fix. ``docs/cycles.md`` lists every
accepted form with an example. :func:`load_cycle_csv` is the same reader with a fixed grid step
and linear resampling (the built-in cycles' files).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hev_msgs_py.bounds import check_positive
from hev_sim.cycles.cycle import MAX_PLAUSIBLE_ACCEL_MPS2, Cycle, CycleError
from hev_sim.cycles.checks import CycleLimits, check_plausible, plausible_units, to_grid
from hev_sim.cycles.text import read_text_columns
from hev_sim.cycles.columns import (SPEED_UNITS, parse_header, speed_factor, time_factor,
                                 unit_from_key)

MAT_SPEED_KEYS = ("speed_vector", "cyc_mps", "cyc_mph", "cyc_kmh", "sch_cycle", "speed_mps",
                  "speed_kmh", "speed_mph", "speed", "v", "velocity", "vehicle_speed")
"""MATLAB variables tried, in order, when no ``key`` is given."""
MAT_TIME_KEYS = ("time_s", "time", "t", "cyc_secs", "time_vector")
"""MATLAB variables taken as the time vector of a speed-only variable of the same length."""
MAT_DEFAULT_UNITS = {"sch_cycle": "m/s"}
"""Units of keys whose names do not say them (ADVISOR's ``sch_cycle`` is [time s, speed m/s])."""
BAG_SPEED_TOPIC = "cycle/speed_ref"
"""Default TwistStamped topic of a bag whose ``twist.linear.x`` is the speed (m/s)."""


def _col_index(header: list[str] | None, wanted, kind: str, path: Path) -> int:
    if isinstance(wanted, int) or (isinstance(wanted, str) and wanted.isdigit() and (
            header is None or wanted not in header)):
        return int(wanted)
    if header is not None:
        low = [h.lower() for h in header]
        if str(wanted).strip().lower() in low:
            return low.index(str(wanted).strip().lower())
    raise CycleError(f"cycle file {path}: no {kind} column {wanted!r}; columns are {header} "
                     f"(or give a 0-based index)")


def _choose_columns(tc, path: Path, time_column, speed_column):
    """(time col or None, speed col, time unit or None, speed unit or None) of a text file.

    With a header: the first speed-like cell and the first time-like cell, one that declares a
    unit preferred (``cycle_sec`` over a ``timestamp`` of dates); a header without a speed-like
    cell is taken positionally (time, speed). Without a header: one column is a speed-only
    trace, two or more are (time, speed, …).
    """
    header = tc.header
    s_col = None if speed_column is None else _col_index(header, speed_column, "speed", path)
    t_col = None if time_column is None else _col_index(header, time_column, "time", path)
    roles = [parse_header(h) for h in header] if header is not None else []
    if s_col is None:
        s_col = next((i for i, (r, _) in enumerate(roles) if r == "speed" and i != t_col), None)
    if t_col is None and time_column is None and roles:   # one with a unit first (not a date)
        times = [i for i, (r, _) in enumerate(roles) if r == "time" and i != s_col]
        t_col = next((i for i in times if roles[i][1] is not None), times[0] if times else None)
    ncols = len(header) if header is not None else (1 if tc.delimiter == "" else 2)
    if s_col is None:
        if ncols == 1:
            s_col = 0
        else:
            t_col = 0 if t_col is None else t_col
            s_col = 1 if t_col == 0 else 0
    elif header is None and time_column is None and ncols >= 2:
        t_col = 0 if s_col != 0 else None
    if header is not None and max(s_col, t_col or 0) >= len(header):
        raise CycleError(f"cycle file {path}: needs a time and a speed column, header is {header}"
                         f" (delimiter not recognised? use , ; tab or blanks)")
    t_unit = roles[t_col][1] if roles and t_col is not None else None
    s_unit = roles[s_col][1] if roles else None
    return t_col, s_col, t_unit, s_unit


def _unit_hint(raw: np.ndarray, dt_s: float, limits: CycleLimits) -> str:
    ok = plausible_units(raw, dt_s, limits)
    return f" (plausible from the values: {ok})" if ok else ""


def _finish(name: str, label: str, t_s, raw_speed, unit_name, *, dt_s, resample, force,
            limits: CycleLimits, source: str, column: str = "") -> Cycle:
    """Units applied, grid, plausibility: the common tail of every reader."""
    raw = np.asarray(raw_speed, dtype=np.float64)
    if unit_name is None:
        hint = _unit_hint(raw[np.isfinite(raw)], 1.0, limits) if raw.size > 1 else ""
        raise CycleError(f"{label}: the speed unit is not declared{column}; pass speed_unit= one of "
                         f"{sorted(SPEED_UNITS)}{hint}, or name the column e.g. speed_kmh or "
                         f"'Speed (km/h)'")
    unit, factor = speed_factor(unit_name)
    step, trace = to_grid(label, t_s, raw * factor, dt_s=dt_s, resample=resample, limits=limits)
    if not force:
        check_plausible(label, trace, step, unit, limits)
    return Cycle(name=name, dt_s=step, trace_speed_mps=trace, source=f"{source}, speed in {unit}")


def _speed_only_time(label: str, n: int, sample_dt_s, dt_s, limits: CycleLimits) -> np.ndarray:
    step = sample_dt_s if sample_dt_s is not None else dt_s
    if step is None:
        raise CycleError(f"{label}: a speed-only trace ({n} samples, no time); pass "
                         f"sample_dt_s= the sample step in s (e.g. sample_dt_s=1 for 1 Hz; on the "
                         f"command line FILE?sample_dt_s=1)")
    step = check_positive(f"{label}: sample_dt_s", float(step), CycleError, unit="s")
    if (n - 1) * step > limits.max_duration_s:
        raise CycleError(f"{label}: {n} samples every {step:g} s last {(n - 1) * step:g} s, over "
                         f"the cap max_duration_s = {limits.max_duration_s:g} s")
    return np.arange(n) * step


def read_text(path: Path, name: str, *, time_column=None, speed_column=None, time_unit=None,
              speed_unit=None, sample_dt_s=None, dt_s=None, resample=None, force=False,
              limits: CycleLimits) -> Cycle:
    """A cycle from a delimited text file (see :mod:`hev_sim.cycles.text`)."""
    label = f"cycle file {path}"

    def choose(tc):
        t_col, s_col, t_unit, s_unit = _choose_columns(tc, path, time_column, speed_column)
        cols = (s_col,) if t_col is None else (t_col, s_col)
        return cols, (t_col, t_unit, s_unit, tc.header, cols)

    arrays, (t_col, t_unit, s_unit, header, cols_used) = read_text_columns(path, choose,
                                                                          limits.max_samples)
    speed = np.frombuffer(arrays[-1], dtype=np.float64)
    if t_col is None:
        t_s = _speed_only_time(label, speed.size, sample_dt_s, dt_s, limits)
    else:
        t_raw = np.frombuffer(arrays[0], dtype=np.float64)
        tu = time_unit or t_unit or "s"
        t_s = t_raw * time_factor(tu)[1]
    col = f" (column {header[cols_used[-1]]!r})" if header is not None else ""
    return _finish(name, label, t_s, speed, speed_unit or s_unit, dt_s=dt_s, resample=resample,
                   force=force, limits=limits, source=f"file {path}", column=col)


MAT_BYTES_PER_SAMPLE = 16
"""Bytes a .mat file's variables may decompress to per allowed sample (an N×2 float64 array)."""
_MI_MATRIX, _MI_COMPRESSED, _MI_INT32 = 14, 15, 5


def _matrix_bytes(elem: bytes, endian: str) -> int:
    """Bytes a miMATRIX element (from its tag on) makes: its stated size, or its dimensions × 8
    (× 16 if complex) if larger (a forged size), read from its first bytes."""
    import struct
    if len(elem) < 8:
        return 0
    kind, nbytes = struct.unpack(endian + "II", elem[:8])
    if kind != _MI_MATRIX:
        return 0
    dims_at = 8 + 16                              # the array-flags subelement comes first
    if len(elem) < dims_at + 8:
        return 8 + nbytes
    complex_ = bool(struct.unpack(endian + "I", elem[16:20])[0] & 0x800)
    dkind, dbytes = struct.unpack(endian + "II", elem[dims_at:dims_at + 8])
    dims = elem[dims_at + 8:dims_at + 8 + dbytes]
    if dkind != _MI_INT32 or len(dims) != dbytes or dbytes % 4:
        return 8 + nbytes
    n = 1
    for d in struct.unpack(endian + f"{dbytes // 4}i", dims):
        n *= max(d, 0)
    return max(8 + nbytes, (16 if complex_ else 8) * n)


def mat_data_bytes(path: Path) -> int:
    """Bytes the variables of a MATLAB v5/v7 file take once read, from the element headers alone
    (each compressed element's first bytes are inflated, never the whole); 0 for a file without a
    v5 header (v4, v7.3, not a .mat: scipy's own errors apply).
    """
    import struct
    import zlib
    with path.open("rb") as fh:
        head = fh.read(128)
        if len(head) < 128 or head[126:128] not in (b"IM", b"MI"):
            return 0
        endian, total = ("<" if head[126:128] == b"IM" else ">"), 0
        while len(tag := fh.read(8)) == 8:
            kind, nbytes = struct.unpack(endian + "II", tag)
            if kind >> 16:                        # a small data element: 4 bytes in the tag
                continue
            first = fh.read(min(nbytes, 512))
            if kind == _MI_COMPRESSED:
                try:
                    total += _matrix_bytes(zlib.decompressobj().decompress(first, 128), endian)
                except zlib.error:
                    return total                  # corrupt: scipy names the error
            else:
                total += _matrix_bytes(tag + first, endian)
            fh.seek(nbytes - len(first) + (0 if kind == _MI_COMPRESSED else (-nbytes) % 8), 1)
    return total


def _mat_arrays(path: Path, limits: CycleLimits) -> dict[str, np.ndarray]:
    import scipy.io
    cap = MAT_BYTES_PER_SAMPLE * limits.max_samples + 2**20     # + 1 MiB for headers, scalars
    need = mat_data_bytes(path)
    if need > cap:
        raise CycleError(f"cycle file {path}: its variables take {need / 2**20:.0f} MiB once read "
                         f"(decompressed), over the cap of {cap / 2**20:.0f} MiB "
                         f"({MAT_BYTES_PER_SAMPLE} B × max_samples = {limits.max_samples}); save "
                         f"only the speed (and time) variables, or raise max_samples")
    try:
        raw = scipy.io.loadmat(str(path), squeeze_me=False)
    except NotImplementedError:
        raise CycleError(f"cycle file {path}: MATLAB v7.3 (HDF5) files are not read; re-save "
                         f"with save(file, vars, '-v7')") from None
    except Exception as exc:  # noqa: BLE001 — scipy raises ValueError/TypeError/OSError variants
        raise CycleError(f"cycle file {path} is not a readable MATLAB .mat file ({exc})") from None
    return {k: v for k, v in raw.items() if not k.startswith("__") and isinstance(v, np.ndarray)
            and v.dtype.kind in "fiu" and v.size >= 2}


def read_mat(path: Path, name: str, *, key=None, speed_unit=None, sample_dt_s=None, dt_s=None,
             resample=None, force=False, limits: CycleLimits, **unused) -> Cycle:
    """A cycle from a MATLAB .mat file: a speed vector, or an (N, 2) [time s, speed] array."""
    label = f"cycle file {path}"
    arrays = _mat_arrays(path, limits)
    if key is None:
        key = next((k for k in MAT_SPEED_KEYS if k in arrays), None)
        if key is None and len(arrays) == 1:
            key = next(iter(arrays))
    if key is None or key not in arrays:
        raise CycleError(f"{label}: no speed variable {'(' + repr(key) + ') ' if key else ''}"
                         f"found; numeric variables are {sorted(arrays)}; pass key=<name>")
    a = np.asarray(arrays[key], dtype=np.float64)
    if a.ndim == 2 and 2 in a.shape and min(a.shape) == 2 and max(a.shape) > 2:
        a = a if a.shape[1] == 2 else a.T
        t_s, speed = a[:, 0], a[:, 1]
    elif a.ndim <= 2 and min(a.shape) == 1 or a.ndim == 1:
        speed = a.ravel()
        t_key = next((k for k in MAT_TIME_KEYS if k in arrays and arrays[k].size == speed.size
                      and k != key), None)
        t_s = (np.asarray(arrays[t_key], dtype=np.float64).ravel() if t_key
               else _speed_only_time(f"{label} variable {key!r}", speed.size, sample_dt_s, dt_s,
                                     limits))
    else:
        raise CycleError(f"{label}: variable {key!r} has shape {a.shape}; want a speed vector or "
                         f"an (N, 2) [time, speed] array")
    if speed.size > limits.max_samples:
        raise CycleError(f"{label}: {speed.size} samples, over the cap max_samples = "
                         f"{limits.max_samples}")
    unit = speed_unit or unit_from_key(key) or MAT_DEFAULT_UNITS.get(key)
    return _finish(name, f"{label} variable {key!r}", t_s, speed, unit, dt_s=dt_s,
                   resample=resample, force=force, limits=limits, source=f"file {path} [{key}]")


def read_bag_speed(path: Path, topic: str = BAG_SPEED_TOPIC, max_samples: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray, list]:
    """(header stamps s, twist.linear.x m/s, topics in the bag) of a TwistStamped bag topic.

    The topic is matched by suffix, so a namespaced ``/car1/cycle/speed_ref`` is found; the read
    stops with a :class:`CycleError` past ``max_samples`` messages.
    """
    from rosbags.typesys import Stores, get_typestore
    from hev_msgs_py.bag import bag_info, read_bag
    from hev_msgs_py.errors import BagError
    want = topic.strip("/")
    try:
        topics = sorted(bag_info(path).topics)
        match = [t for t in topics if t.strip("/").endswith(want)][:1]
        store = get_typestore(Stores.ROS2_JAZZY)
        stamps, values = [], []
        for m in read_bag(path, topics=match) if match else ():
            msg = store.deserialize_cdr(m.data, m.msgtype)
            stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            values.append(float(msg.twist.linear.x))
            if max_samples is not None and len(values) > max_samples:
                raise CycleError(f"bag {path}: topic {match[0]!r} has more than max_samples = "
                                 f"{max_samples} messages; raise the cap (max_samples=…)")
    except BagError as exc:
        raise CycleError(f"{exc}; give an MCAP file or a rosbag2 folder with metadata.yaml") from None
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise CycleError(f"bag {path}: topic {topic!r} is not a TwistStamped speed ({exc})") from None
    return np.asarray(stamps), np.asarray(values), topics


def read_mcap(path: Path, name: str, *, topic=None, dt_s=None, resample=None, force=False,
              limits: CycleLimits, **unused) -> Cycle:
    """A cycle from the speed topic (TwistStamped, m/s) of an MCAP bag or rosbag2 folder."""
    topic = topic or BAG_SPEED_TOPIC
    stamps, speeds, topics = read_bag_speed(path, topic, limits.max_samples)
    if speeds.size < 2:
        raise CycleError(f"bag {path}: topic {topic!r} has {speeds.size} samples (need ≥ 2); "
                         f"topics in the bag: {topics}; pass topic=")
    return _finish(name, f"bag {path} topic {topic!r}", stamps, speeds, "m/s", dt_s=dt_s,
                   resample=resample, force=force, limits=limits, source=f"bag {path} {topic}")


TEXT_SUFFIXES = (".csv", ".tsv", ".txt", ".dat", ".tab", ".prn")
"""Suffixes read as delimited text (any other non-.mat/.mcap suffix is tried as text too)."""
FILE_SUFFIXES = TEXT_SUFFIXES + (".mat", ".mcap")
"""Every suffix the loader knows."""


def is_bag(path: Path) -> bool:
    """An MCAP file or a rosbag2 folder."""
    return path.suffix.lower() == ".mcap" or (path.is_dir() and (path / "metadata.yaml").exists())


def check_readable(path: Path) -> None:
    """Refuse, before anything opens it, a cycle file (or a file of a rosbag2 folder) that is not
    a regular file: reading a FIFO, socket or device blocks for ever or never ends."""
    from hev_sim.configtools import check_regular_file
    if path.is_dir():
        for part in sorted(path.iterdir()):
            if not part.is_dir():
                check_regular_file(part, "bag file", CycleError)
        return
    check_regular_file(path, "cycle file", CycleError)


def load_cycle_file(path: str | Path, name: str, **opts) -> Cycle:
    """Read a cycle file of any accepted form (see the module docstring); ``opts`` as load_cycle."""
    path = Path(path)
    limits = opts.pop("limits")
    if not path.exists():
        raise CycleError(f"cycle file {path} does not exist; check the path")
    if path.is_dir() and not is_bag(path):
        raise CycleError(f"cycle file {path} is a folder (not a rosbag2 bag: no metadata.yaml)")
    check_readable(path)
    if is_bag(path):
        return read_mcap(path, name, limits=limits, **opts)
    size = path.stat().st_size
    if size > limits.max_file_bytes:
        raise CycleError(f"cycle file {path} is {size / 2**20:.1f} MiB, over the cap "
                         f"max_file_bytes = {limits.max_file_bytes / 2**20:.0f} MiB; raise it "
                         f"(max_file_bytes=…) for a longer trace, or decimate the file")
    if path.suffix.lower() == ".mat":
        return read_mat(path, name, limits=limits, **opts)
    for k in ("key", "topic"):
        if opts.pop(k, None) is not None:
            raise CycleError(f"cycle file {path}: {k}= applies to .mat/.mcap files only")
    return read_text(path, name, limits=limits, **opts)


def load_cycle_csv(path: str | Path, *, name: str | None = None, dt_s: float = 1.0,
                   time_column: str | None = None, speed_column: str | None = None,
                   time_unit: str | None = None, speed_unit: str | None = None,
                   max_abs_accel_mps2: float = MAX_PLAUSIBLE_ACCEL_MPS2) -> Cycle:
    """A cycle from a text file with (time, speed) columns, resampled linearly to ``dt_s``.

    The text reader of :func:`load_cycle_file` (``hev_sim.cycles.text``: delimiter, header and
    units recognised as in docs/cycles.md) with a fixed ``dt_s`` and linear resampling, the form
    the built-in cycles' own files (``time_s,speed_mps``) are read in.

    Args:
        path: the file.
        name: cycle name (default: the file stem).
        dt_s: step of the resampled grid, s.
        time_column, speed_column: header names (or 0-based indices) instead of the detected ones.
        time_unit: e.g. ``s``, ``min``, ``h`` (default: from the header, else s).
        speed_unit: e.g. ``m/s``, ``km/h``, ``mph`` (default: from the header).
        max_abs_accel_mps2: plausibility limit on |acceleration| between samples, m/s².

    Raises:
        CycleError: missing file or column, undeclared or unknown unit, bad numbers, an
            implausible trace (the message names the file and the fix).
    """
    path = Path(path)
    limits = CycleLimits.with_overrides(max_abs_accel_mps2=max_abs_accel_mps2)
    return load_cycle_file(path, name or path.stem, time_column=time_column,
                           speed_column=speed_column, time_unit=time_unit,
                           speed_unit=speed_unit, dt_s=dt_s, resample="linear", limits=limits)
