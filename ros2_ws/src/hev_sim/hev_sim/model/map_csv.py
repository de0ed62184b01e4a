"""The CSV map format: 2-D matrix maps and 1-D tables, with clear errors for bad files.

Documented in docs/model.md:

* 2-D "matrix" map: optional ``#`` comment lines, then a header row whose first cell is
  ``<row-axis>_<unit>\\<column-axis>_<unit>`` (e.g. ``speed_rpm\\torque_nm``) followed by the column
  axis values, then one row per row-axis value: the axis value, then the map values.
  Row-axis units: ``rpm`` or ``rad_s`` (also ``radps``); column-axis unit ``nm``.
* 1-D "table": optional ``#`` comment lines, a header of column names (case-insensitive), one row
  per point; the caller names the x and y columns it needs.

Grids read here become :class:`hev_sim.model.maps.Map1D` / :class:`hev_sim.model.maps.Map2D` (which resample
non-uniform axes).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from hev_sim.errors import HevSimError
from hev_sim.units import RPM_TO_RAD_S


class MapError(HevSimError):
    """A map file or grid is malformed; the message names the file/field and the fix."""


def _read_rows(path: Path) -> list[list[str]]:
    """Non-comment, non-empty CSV rows of a file, with a clear error if it is missing."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise MapError(f"map file {path} does not exist; check the path") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return [[c.strip() for c in row] for row in csv.reader(lines)]


def _floats(path, where: str, cells) -> np.ndarray:
    try:
        return np.array([float(c) for c in cells])
    except ValueError:
        raise MapError(f"map file {path}: {where} has a non-numeric cell {cells!r}") from None


def _axis_scale(path, label: str, kind: str) -> float:
    """Factor converting an axis label's unit to SI, e.g. 'speed_rpm' → π/30."""
    unit = label.strip().lower().rsplit("_", 1)[-1] if "_" in label else ""
    if kind == "speed":
        if label.lower().endswith(("rad_s", "radps")):
            return 1.0
        if unit == "rpm":
            return RPM_TO_RAD_S
    elif kind == "torque" and unit == "nm":
        return 1.0
    raise MapError(f"map file {path}: axis label '{label}' must name a {kind} with unit "
                   f"({'speed_rpm or speed_rad_s' if kind == 'speed' else 'torque_nm'})")


def load_matrix_csv(path, name: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a 2-D CSV map: returns (speed_rad_s axis, torque_nm axis, values (n_speed, n_torque)).

    Raises:
        MapError: missing file, bad header, ragged rows, non-numeric cells, unknown units.
    """
    rows = _read_rows(path)
    if len(rows) < 3 or "\\" not in rows[0][0]:
        raise MapError(f"map file {path}: first row must be 'speed_<unit>\\torque_nm,<torques…>' "
                       f"followed by at least 2 data rows")
    row_label, col_label = rows[0][0].split("\\", 1)
    sx, sy = _axis_scale(path, row_label, "speed"), _axis_scale(path, col_label, "torque")
    y = _floats(path, "header", rows[0][1:]) * sy
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(rows[0]):
            raise MapError(f"map file {path}: data row {i} has {len(r)} cells, header has "
                           f"{len(rows[0])}; every row needs one value per column")
    body = np.array([_floats(path, f"row {i}", r) for i, r in enumerate(rows[1:], 2)])
    return body[:, 0] * sx, y, body[:, 1:]


def load_table_csv(path, columns: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read named columns (case-insensitive) from a 1-D CSV table.

    Raises:
        MapError: missing file, missing column (lists those present), non-numeric cell.
    """
    rows = _read_rows(path)
    header = [h.lower() for h in rows[0]] if rows else []
    out = {}
    for col in columns:
        if col.lower() not in header:
            raise MapError(f"map file {path}: column '{col}' missing; columns present: {header}")
        j = header.index(col.lower())
        out[col] = _floats(path, f"column '{col}'", [r[j] for r in rows[1:]])
    return out


def speed_column(path) -> np.ndarray:
    """Speed column of a 1-D table in rad/s, accepting speed_rad_s, speed_radps or speed_rpm."""
    for name, scale in (("speed_rad_s", 1.0), ("speed_radps", 1.0), ("speed_rpm", RPM_TO_RAD_S)):
        try:
            return load_table_csv(path, (name,))[name] * scale
        except MapError:  # try the next spelling
            continue
    raise MapError(f"{path}: needs a speed column named speed_rad_s, speed_radps or speed_rpm")
