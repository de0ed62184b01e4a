"""Seed statistics: mean ± 95 % confidence half-width with Student's t, and per-episode bands.

With n seeds the half-width is ``t_{1-(1-c)/2, n-1} · s / sqrt(n)``, s the sample standard
deviation (ddof = 1). With one seed there is no interval: the half-width is NaN and the
formatter prints the mean alone. NaN values (e.g. a run that never reached the threshold)
are dropped before the statistics and counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as _sp


#: Confidence level of every interval in the study's tables and figures.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class SeedStat:
    """Summary of one quantity over seeds."""

    mean: float
    """Mean over the finite values (NaN when there are none)."""
    half_width: float
    """Half-width of the confidence interval (NaN when fewer than two finite values)."""
    n: int
    """Number of finite values used."""
    n_missing: int = 0
    """Number of NaN values dropped (e.g. threshold never reached)."""

    @property
    def low(self) -> float:
        """Lower end of the interval."""
        return self.mean - self.half_width

    @property
    def high(self) -> float:
        """Upper end of the interval."""
        return self.mean + self.half_width

    def format(self, digits: int = 3) -> str:
        """``mean ± hw`` (or the mean alone for one seed, ``n/a`` for none)."""
        if self.n == 0:
            return "n/a"
        text = f"{self.mean:.{digits}g}" if abs(self.mean) < 1e4 else f"{self.mean:.0f}"
        if math.isfinite(self.half_width):
            text += f" ± {self.half_width:.{max(digits - 1, 1)}g}"
        if self.n_missing:
            text += f" ({self.n_missing} n/r)"
        return text


def t_quantile(n: int, confidence: float = CONFIDENCE) -> float:
    """Two-sided Student-t quantile for ``n`` samples (n − 1 degrees of freedom)."""
    if n < 2:
        raise ValueError(f"t_quantile needs n ≥ 2 samples, got n={n}")
    return float(_sp.t.ppf(1.0 - (1.0 - confidence) / 2.0, n - 1))


def seed_stat(values, confidence: float = CONFIDENCE) -> SeedStat:
    """Mean and Student-t confidence half-width of ``values`` (one per seed)."""
    arr = np.asarray(values, dtype=float).ravel()
    finite = arr[np.isfinite(arr)]
    n, missing = int(finite.size), int(arr.size - finite.size)
    if n == 0:
        return SeedStat(math.nan, math.nan, 0, missing)
    mean = float(finite.mean())
    if n < 2:
        return SeedStat(mean, math.nan, n, missing)
    hw = t_quantile(n, confidence) * float(finite.std(ddof=1)) / math.sqrt(n)
    return SeedStat(mean, hw, n, missing)


def curve_band(curves, confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """Per-episode mean and CI half-width of equal-length curves (seeds × episodes).

    Curves of different lengths are cut to the shortest. The half-width is zero for one curve.

    Returns:
        (mean, half_width), arrays of shape (episodes,).
    """
    rows = [np.asarray(c, dtype=float).ravel() for c in curves]
    if not rows:
        raise ValueError("curve_band needs at least one curve")
    length = min(r.size for r in rows)
    mat = np.stack([r[:length] for r in rows])
    mean = mat.mean(axis=0)
    if mat.shape[0] < 2:
        return mean, np.zeros_like(mean)
    hw = t_quantile(mat.shape[0], confidence) * mat.std(axis=0, ddof=1) / math.sqrt(mat.shape[0])
    return mean, hw
