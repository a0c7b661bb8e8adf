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


def rate_ci(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """Rate ``k / n`` and its Wilson score interval ``(rate, low, high)`` (nan for ``n = 0``):
    unlike mean ± t, it stays inside [0, 1] and is not empty when ``k`` is 0."""
    if n == 0:
        return math.nan, math.nan, math.nan
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    return k / n, float(ci.low), float(ci.high)


def fmt(mean: float, half: float | None = None, digits: int = 1) -> str:
    """``mean ± half`` with ``digits`` decimals; "—" for an undefined mean or half-width."""
    if math.isnan(mean):
        return "—"
    if half is None:
        return f"{mean:.{digits}f}"
    if math.isnan(half):
        return f"{mean:.{digits}f} ± —"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"
