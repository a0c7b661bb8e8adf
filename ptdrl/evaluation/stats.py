"""Confidence intervals and number formatting for the result tables."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its t-distribution confidence interval (nan where undefined)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    half = stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half)


def fmt(mean: float, half: float | None = None, digits: int = 1) -> str:
    """``mean ± half`` with ``digits`` decimals; "—" for an undefined mean or half-width."""
    if math.isnan(mean):
        return "—"
    if half is None:
        return f"{mean:.{digits}f}"
    if math.isnan(half):
        return f"{mean:.{digits}f} ± —"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"
