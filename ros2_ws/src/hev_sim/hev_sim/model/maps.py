"""Grid maps on uniform axes and the array namespaces the physics is written over.

One implementation of the physics serves both a single vehicle and N vehicles: every component
function takes an *ops* namespace first — :data:`NUMPY_OPS` (numpy arrays of any broadcast shape)
or :data:`SCALAR_OPS` (plain Python floats, several times faster than a length-1 array) — and uses only the
operations listed on :class:`_NumpyOps`.

Maps are stored on **uniform** axes so a lookup is index arithmetic (no search). A grid read from a
CSV file with non-uniform spacing is resampled onto a uniform grid of its smallest spacing
(bilinear; exact at the original nodes on uniform sub-grids). Lookups clamp to the grid edges.

The CSV map format (docs/model.md) is read by :mod:`hev_sim.model.map_csv`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hev_sim.model.map_csv import MapError

__all__ = ["NUMPY_OPS", "SCALAR_OPS", "Map1D", "Map2D"]

_UNIFORM_RTOL = 1e-6
"""Relative tolerance on axis spacing below which an axis counts as uniform."""


class _NumpyOps:
    """Array namespace over numpy (any broadcast shape)."""

    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    abs = staticmethod(np.abs)
    sqrt = staticmethod(np.sqrt)
    is_scalar = False

    @staticmethod
    def clip(x, lo, hi):
        """Clamp x to [lo, hi] elementwise."""
        r = np.maximum(x, lo)                      # a fresh float array is clamped in place
        in_place = type(r) is np.ndarray and r.dtype == np.float64
        return np.minimum(r, hi, out=r) if in_place else np.minimum(r, hi)

    @staticmethod
    def logical_not(b):
        """Elementwise boolean negation."""
        return np.logical_not(b)

    @staticmethod
    def interp1(m: "Map1D", x):
        """Linear interpolation of a :class:`Map1D` (clamped at the ends)."""
        i, f = _NumpyOps.interp1_cell(m, x)
        return m.cell_cols[0].take(i) + m.cell_cols[1].take(i) * f

    @staticmethod
    def interp1_cell(m: "Map1D", x):
        """Cell index and fraction of x on a :class:`Map1D`'s axis (clamped; see Map1D.cell_cols)."""
        f = np.asarray((x - m.x0) * m.inv_dx if m.x0 else x * m.inv_dx, dtype=float)
        np.maximum(f, 0.0, out=f)
        np.minimum(f, m.top, out=f)
        i = f.astype(np.intp)                      # = n_cells at the top end: the padding cell
        f -= i
        return i, f

    @staticmethod
    def interp2(m: "Map2D", x, y):
        """Bilinear interpolation of a :class:`Map2D` (clamped, mirrored if a quarter map)."""
        return _NumpyOps.interp2_y(m, _NumpyOps.interp2_x(m, x), y)

    @staticmethod
    def interp2_x(m: "Map2D", x):
        """The x part of :meth:`interp2` (cell row offset, fraction), reusable for many y at one x."""
        if m.mirror:
            x = np.abs(x)
        fx = np.asarray((x - m.x0) * m.inv_dx if m.x0 else x * m.inv_dx, dtype=float)
        if not m.nonneg:                          # a mirrored map at the origin needs no lower clamp
            np.maximum(fx, 0.0, out=fx)
        np.minimum(fx, m.x_top, out=fx)
        ix = fx.astype(np.intp)
        np.minimum(ix, m.nx - 2, out=ix)
        fx -= ix
        ix *= m.ny - 1
        return ix, fx

    @staticmethod
    def interp2_y(m: "Map2D", x_part, y):
        """Finish :meth:`interp2` at y from :meth:`interp2_x`'s result (which it leaves unchanged)."""
        ix, fx = x_part
        if m.mirror:
            y = np.abs(y)
        fy = np.asarray((y - m.y0) * m.inv_dy if m.y0 else y * m.inv_dy, dtype=float)
        if not m.nonneg:
            np.maximum(fy, 0.0, out=fy)
        np.minimum(fy, m.y_top, out=fy)
        iy = fy.astype(np.intp)
        np.minimum(iy, m.ny - 2, out=iy)
        fy -= iy
        c = m.cells.take(ix + iy, axis=0)              # one gather of the 4 cell coefficients per point
        out = (c[..., 3] * fy + c[..., 2]) * fx   # a + b·fy + (c + d·fy)·fx, with few temporaries
        out += c[..., 1] * fy
        out += c[..., 0]
        return out

    @staticmethod
    def any(b):
        """True if any element is true."""
        return bool(b.any()) if type(b) is np.ndarray else bool(np.any(b))

    @staticmethod
    def select(values: list, mask):
        """The elements of a list of equal-length 1-D arrays where mask holds, and the indices."""
        idx = np.flatnonzero(mask)
        return [v[idx] for v in values], idx

    @staticmethod
    def merge(values: list, subset: list, idx) -> list:
        """Write a :meth:`select`-ed subset back into copies of the full arrays (same order)."""
        out = []
        for v, sub in zip(values, subset, strict=True):
            same = type(v) is np.ndarray and v.dtype == getattr(sub, "dtype", None)
            full = v.copy() if same else np.array(v, dtype=np.result_type(v, sub))
            full[idx] = sub
            out.append(full)
        return out


class _ScalarOps:
    """Scalar namespace over Python floats (one vehicle, no numpy overhead)."""

    minimum = staticmethod(min)
    maximum = staticmethod(max)
    abs = staticmethod(abs)
    sqrt = staticmethod(math.sqrt)
    any = staticmethod(bool)
    is_scalar = True

    @staticmethod
    def where(c, a, b):
        """a if c else b."""
        return a if c else b

    @staticmethod
    def clip(x, lo, hi):
        """Clamp x to [lo, hi]."""
        return lo if x < lo else (hi if x > hi else x)

    @staticmethod
    def logical_not(b):
        """Boolean negation."""
        return not b

    @staticmethod
    def select(values: list, mask):
        """One vehicle: the subset is the whole (the caller only asks when mask holds)."""
        return values, None

    @staticmethod
    def merge(values: list, subset: list, idx) -> list:
        """One vehicle: the subset replaces the whole."""
        return subset

    @staticmethod
    def interp1(m: "Map1D", x):
        """Linear interpolation of a :class:`Map1D` at a float (clamped)."""
        f = (x - m.x0) * m.inv_dx
        f = 0.0 if f < 0.0 else (m.top if f > m.top else f)
        i = int(f)
        if i >= m.n_cells:
            i = m.n_cells - 1
        c0, c1 = m.cells_list[i]
        return c0 + c1 * (f - i)

    @staticmethod
    def interp2(m: "Map2D", x, y):
        """Bilinear interpolation of a :class:`Map2D` at floats (clamped, mirrored if quarter)."""
        if m.mirror:
            x, y = abs(x), abs(y)
        fx = (x - m.x0) * m.inv_dx
        fy = (y - m.y0) * m.inv_dy
        fx = 0.0 if fx < 0.0 else (m.x_top if fx > m.x_top else fx)
        fy = 0.0 if fy < 0.0 else (m.y_top if fy > m.y_top else fy)
        ix, iy = int(fx), int(fy)
        if ix > m.nx - 2:
            ix = m.nx - 2
        if iy > m.ny - 2:
            iy = m.ny - 2
        fy -= iy
        c0, c1, c2, c3 = m.cells_list[ix * (m.ny - 1) + iy]
        return c0 + c1 * fy + (c2 + c3 * fy) * (fx - ix)

    @staticmethod
    def interp2_x(m: "Map2D", x):
        """The x part of :meth:`interp2` at a float: (cell row offset, fraction)."""
        fx = ((abs(x) if m.mirror else x) - m.x0) * m.inv_dx
        fx = 0.0 if fx < 0.0 else (m.x_top if fx > m.x_top else fx)
        ix = int(fx)
        if ix > m.nx - 2:
            ix = m.nx - 2
        return ix * (m.ny - 1), fx - ix

    @staticmethod
    def interp2_y(m: "Map2D", x_part, y):
        """Finish :meth:`interp2` at the float y from :meth:`interp2_x`'s result."""
        row, fx = x_part
        fy = ((abs(y) if m.mirror else y) - m.y0) * m.inv_dy
        fy = 0.0 if fy < 0.0 else (m.y_top if fy > m.y_top else fy)
        iy = int(fy)
        if iy > m.ny - 2:
            iy = m.ny - 2
        fy -= iy
        c0, c1, c2, c3 = m.cells_list[row + iy]
        return c0 + c1 * fy + (c2 + c3 * fy) * fx


NUMPY_OPS = _NumpyOps()
"""Array namespace for N vehicles."""
SCALAR_OPS = _ScalarOps()
"""Scalar namespace for one vehicle."""


def _uniform_axis(name: str, axis: np.ndarray) -> tuple[float, float, int, bool]:
    """Return (start, step, n, was_uniform) of an axis, validating it."""
    axis = np.asarray(axis, dtype=float)
    if axis.ndim != 1 or axis.size < 2:
        raise MapError(f"map axis '{name}' needs at least 2 points; got shape {axis.shape}")
    if not np.all(np.isfinite(axis)):
        raise MapError(f"map axis '{name}' has non-finite values; give finite numbers")
    steps = np.diff(axis)
    if np.any(steps <= 0):
        raise MapError(f"map axis '{name}' must be strictly increasing (check the order of rows/columns)")
    uniform = bool(np.ptp(steps) <= _UNIFORM_RTOL * steps.max())
    if uniform:
        return float(axis[0]), float(steps.mean()), axis.size, True
    step = float(steps.min())                      # the smallest step, covering the whole span
    n = int(math.ceil((axis[-1] - axis[0]) / step * (1.0 - _UNIFORM_RTOL))) + 1
    return float(axis[0]), step, n, False


@dataclass(frozen=True, eq=False)
class Map1D:
    """y(x) on a uniform x axis, linear interpolation, clamped at the ends."""

    x0: float
    """First x value."""
    dx: float
    """Axis step (> 0)."""
    values: np.ndarray
    """y values, shape (n,)."""

    def __post_init__(self):
        v = np.ascontiguousarray(self.values, dtype=float)
        cells = np.stack([v[:-1], np.diff(v)], axis=1)          # value and step per cell
        # one padding cell for x at the top end, holding the last cell's value there (same rounding)
        padded = np.vstack([cells, [cells[-1, 0] + cells[-1, 1] * 1.0, 0.0]])
        for name, val in (("values", v), ("cells", cells), ("cells_list", cells.tolist()),
                          ("cell_cols", tuple(np.ascontiguousarray(col) for col in padded.T)),
                          ("inv_dx", 1.0 / self.dx), ("top", float(v.size - 1)),
                          ("axis", self.x0 + self.dx * np.arange(v.size)),
                          ("n_cells", v.size - 1)):
            object.__setattr__(self, name, val)

    @classmethod
    def from_points(cls, name: str, x, y) -> "Map1D":
        """Build from (possibly non-uniform) points; resamples onto a uniform axis if needed."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if y.shape != x.shape:
            raise MapError(f"map '{name}': {y.size} values for {x.size} axis points")
        if not np.all(np.isfinite(y)):
            raise MapError(f"map '{name}' has non-finite values; fill the gaps")
        x0, dx, n, uniform = _uniform_axis(name, x)
        if not uniform:
            y = np.interp(x0 + dx * np.arange(n), x, y)
        return cls(x0, dx, y)

    def __call__(self, o, x):
        """Interpolate at x using array namespace o."""
        return o.interp1(self, x)

    @property
    def x_max(self) -> float:
        """Last x value."""
        return self.x0 + self.dx * self.top


@dataclass(frozen=True, eq=False)
class Map2D:
    """z(x, y) on a uniform grid, bilinear, clamped; ``mirror`` reads |x|, |y| (a quarter map)."""

    x0: float
    """First x value."""
    dx: float
    """x step (> 0)."""
    y0: float
    """First y value."""
    dy: float
    """y step (> 0)."""
    values: np.ndarray
    """z values, shape (nx, ny)."""
    mirror: bool = False
    """True: the map covers x ≥ 0, y ≥ 0 and other quadrants are its mirror image."""

    def __post_init__(self):
        v = np.ascontiguousarray(self.values, dtype=float)
        a, b = v[:-1, :-1], v[:-1, 1:]                   # corners (i, j), (i, j+1)
        c, d = v[1:, :-1], v[1:, 1:]                     # corners (i+1, j), (i+1, j+1)
        cells = np.stack([a, b - a, c - a, d - c - b + a], axis=-1).reshape(-1, 4)
        for name, val in (("values", v), ("cells", cells), ("cells_list", cells.tolist()),
                          ("cell_cols", tuple(np.ascontiguousarray(col) for col in cells.T)),
                          ("nx", v.shape[0]), ("ny", v.shape[1]), ("inv_dx", 1.0 / self.dx),
                          ("inv_dy", 1.0 / self.dy), ("x_top", float(v.shape[0] - 1)),
                          ("y_top", float(v.shape[1] - 1)),
                          ("nonneg", bool(self.mirror and self.x0 == 0.0 and self.y0 == 0.0))):
            object.__setattr__(self, name, val)

    @classmethod
    def from_grid(cls, name: str, x, y, z) -> "Map2D":
        """Build from axes and a (len(x), len(y)) value grid; quarter map if both axes start at 0."""
        z = np.asarray(z, dtype=float)
        if z.shape != (np.size(x), np.size(y)):
            raise MapError(f"map '{name}': values have shape {z.shape}, axes need "
                           f"({np.size(x)}, {np.size(y)}); one row per row-axis value")
        if not np.all(np.isfinite(z)):
            raise MapError(f"map '{name}' has non-finite values; fill the gaps")
        x0, dx, nx, ux = _uniform_axis(f"{name} rows", x)
        y0, dy, ny, uy = _uniform_axis(f"{name} columns", y)
        if not (ux and uy):
            z = _resample(np.asarray(x, float), np.asarray(y, float), z,
                          x0 + dx * np.arange(nx), y0 + dy * np.arange(ny))
        mirror = x0 >= 0.0 and y0 >= 0.0
        return cls(x0, dx, y0, dy, z, mirror)

    def __call__(self, o, x, y):
        """Interpolate at (x, y) using array namespace o."""
        return o.interp2(self, x, y)

    @classmethod
    def uniform_grid(cls, name: str, x, y, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Axes and values of :meth:`from_grid`'s uniform grid (resampled if needed), as arrays."""
        m = cls.from_grid(name, x, y, z)
        return (*m.axes(), m.values)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """The (x, y) axis values."""
        return (self.x0 + self.dx * np.arange(self.nx), self.y0 + self.dy * np.arange(self.ny))


def _resample(x, y, z, xn, yn) -> np.ndarray:
    """Bilinear resampling of z(x, y) onto the axes xn, yn."""
    rows = np.array([np.interp(yn, y, row) for row in z])
    return np.array([np.interp(xn, x, col) for col in rows.T]).T
