"""Markdown tables of evaluation records."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ptdrl.evaluation.rollout import OUTCOMES
from ptdrl.evaluation.stats import fmt, mean_ci


def outcome_table(
    records: list[dict], methods: Sequence[str], w_values: Sequence[float], label: str = "method"
) -> str:
    """Markdown table, one row per method of :func:`~ptdrl.evaluation.rollout.rollout_episodes`
    records: outcome rates, time of successes and cumulative reward (mean ± 95% CI), median
    minimum distance to humans, fraction of steps within ``d``, mean speed."""
    head = (
        [label, "success", "collision", "timeout", "time of successes (s)"]
        + [f"reward (w={x:g})" for x in w_values]
        + ["min human dist (m, median)", "steps < d", "mean speed (m/s)"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for name in methods:
        rs = [r for r in records if r["method"] == name]
        n = len(rs)
        rate = {o: sum(r["outcome"] == o for r in rs) / n for o in OUTCOMES}
        times = [r["time_s"] for r in rs if r["outcome"] == "success"]
        row = [name] + [f"{rate[o]:.2f}" for o in OUTCOMES] + [fmt(*mean_ci(times))]
        row += [fmt(*mean_ci([r[f"reward_w{x:g}"] for r in rs])) for x in w_values]
        gaps = [r["min_human_dist"] for r in rs]
        row += [
            fmt(float(np.median(gaps)), digits=2),
            fmt(float(np.mean([r["near_frac"] for r in rs])), digits=2),
            fmt(float(np.mean([r["mean_speed"] for r in rs])), digits=2),
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)
