"""PTDRL-8 trained with w = 2 against PTDRL-8 trained with w = 1, both scored at w = 2 (and at
w = 1), on the same 70 routes: the 3 seeds of each multirun (its jobs' ``evaluate/results.json``),
the mean over seeds with the 95 % CI across seeds, and the difference with the CI across seeds
(the 3 x 3 pairs of seeds are not independent: the difference of the two seed means, with a
Welch-style CI from the two across-seed spreads) and the paired per-route CI (per route each
study's seed mean, then a t interval over routes).

    python docs/results/2026-12-23_w2_800k/w_compare.py <w=1 multirun> <w=2 multirun>
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from ptdrl.evaluation.stats import mean_ci

METHOD = "PTDRL-8"


def _per_route(sweep: Path, key: str) -> np.ndarray:
    """[seeds, routes]: each job's PTDRL-8 reward per route (routes in episode order)."""
    rows = []
    for job in sorted(p for p in sweep.iterdir() if (p / "evaluate" / "results.json").is_file()):
        records = json.loads((job / "evaluate" / "results.json").read_text())
        mine = sorted((r for r in records if r["method"] == METHOD), key=lambda r: r["episode"])
        rows.append([r[key] for r in mine])
    return np.array(rows)


def main(w1_sweep: str, w2_sweep: str) -> None:
    print(
        "| scored at | trained w = 1 | trained w = 2 | Δ (w2 − w1) | CI across seeds | paired per-route CI |"
    )
    print("|---|---|---|---|---|---|")
    for key in ("reward_w2", "reward_w1"):
        a, b = _per_route(Path(w1_sweep), key), _per_route(Path(w2_sweep), key)
        ma, ca = mean_ci(a.mean(1))
        mb, cb = mean_ci(b.mean(1))
        # Welch: the across-seed CI of a difference of two independent 3-seed means
        va, vb = a.mean(1).var(ddof=1) / len(a), b.mean(1).var(ddof=1) / len(b)
        dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
        seed_ci = stats.t.ppf(0.975, dof) * math.sqrt(va + vb)
        _, route_ci = mean_ci(b.mean(0) - a.mean(0))
        print(
            f"| w = {key[-1]} | {ma:.0f} ± {ca:.0f} | {mb:.0f} ± {cb:.0f} | {mb - ma:+.0f} "
            f"| ± {seed_ci:.0f} | ± {route_ci:.0f} |"
        )


if __name__ == "__main__":
    main(*sys.argv[1:3])
