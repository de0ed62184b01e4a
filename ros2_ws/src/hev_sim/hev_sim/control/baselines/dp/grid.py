"""The grids of the dynamic-programming baseline: SoC and engine-power nodes, interpolation on them
and the soft terminal cost (pure numpy; no model, no solver)."""
from __future__ import annotations

import numpy as np


def soc_grid(soc_min: float, soc_max: float, soc_step: float, anchor: float | None = None
             ) -> np.ndarray:
    """Uniform SoC grid covering [soc_min, soc_max] with spacing ≤ soc_step.

    Without ``anchor`` the grid runs from soc_min to soc_max exactly. With ``anchor`` (SoC_0) the
    nodes are anchor + i·soc_step, extended to the first node at or beyond each end, so SoC_0 and
    the terminal band edges SoC_0 ± m·soc_step are nodes.
    """
    if not soc_max > soc_min:
        raise ValueError(f"DPConfig: soc_max ({soc_max}) must exceed soc_min ({soc_min})")
    if anchor is None:
        n = int(np.ceil((soc_max - soc_min) / soc_step - 1e-9)) + 1
        return np.linspace(soc_min, soc_max, n)
    below = int(np.ceil((anchor - soc_min) / soc_step - 1e-9))
    above = int(np.ceil((soc_max - anchor) / soc_step - 1e-9))
    return anchor + soc_step * np.arange(-below, above + 1)


def power_grid(power_max_w: float, power_step_w: float) -> np.ndarray:
    """Engine power grid 0, step, …, power_max_w (W); 0 W is engine off."""
    n = int(np.floor(power_max_w / power_step_w + 1e-9)) + 1
    grid = np.arange(n) * power_step_w
    if grid[-1] < power_max_w - 1e-9:
        grid = np.append(grid, power_max_w)
    return grid


def interp_uniform(values: np.ndarray, lo: float, step: float, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (on lo + i·step) at ``x``; ∞ outside the grid.

    Next to an infeasible (∞) node the value of the *nearer* node is used: a point within half a
    cell of a feasible node counts as feasible. (Requiring both neighbours finite would erode the
    feasible set by up to a cell per step wherever the transition is forced — e.g. regenerative
    braking, when every command gives the same SoC change — and make long cycles infeasible.)
    """
    n = values.shape[0]
    pos = (x - lo) / step
    outside = (pos < -1e-7) | (pos > n - 1 + 1e-7)
    pos = np.clip(pos, 0.0, n - 1)
    i0 = np.minimum(pos.astype(np.intp), n - 2)
    w = pos - i0
    a, b = values[i0], values[i0 + 1]
    with np.errstate(invalid="ignore"):
        out = (1.0 - w) * a + w * b
    bad = ~np.isfinite(out)
    if bad.any():
        near = np.where(w[bad] <= 0.5, a[bad], b[bad])
        out[bad] = near
    out[outside] = np.inf
    return out


def terminal_cost(grid: np.ndarray, soc0: float, tol: float, penalty_per_soc: float) -> np.ndarray:
    """J_N: 0 inside |SoC − SoC_0| ≤ tol, rising linearly at ``penalty_per_soc`` outside.

    A soft (finite, piecewise-linear) terminal constraint: linear interpolation reproduces it
    exactly, so it propagates without erosion through stretches where the SoC change is forced.
    The slope is far above the fuel value of charge, so DP leaves the band only if it must;
    :func:`solve_model` then reports the solution infeasible.
    """
    return penalty_per_soc * np.maximum(np.abs(grid - soc0) - tol, 0.0)
