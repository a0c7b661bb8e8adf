"""The 3 seeds' PTDRL-8 against the baselines in one evaluation (``evaluate.ptdrl`` entries
``PTDRL-8-s0``, ``-s1``, ``-s2`` beside the baselines, as ``eval_maps.sh`` ran them): the mean
over seeds with the 95 % CI across seeds, and each baseline's difference with the CI across
seeds and the paired per-route CI (per route the seeds' mean, then a t interval over routes),
as ``experiments/sweep_summary.py`` computes them for a multirun.

    python docs/results/2026-12-23_g998_800k/seeds_table.py <evaluation folder>/results.json [key]

``key``: the record field scored (default ``reward_w1``; ``reward_w2`` for w = 2).
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np

from ptdrl.evaluation.stats import mean_ci

SEEDS = ("PTDRL-8-s0", "PTDRL-8-s1", "PTDRL-8-s2")


def main(path: str, key: str = "reward_w1") -> None:
    records = json.load(open(path))
    per = defaultdict(dict)  # method -> episode -> record
    for r in records:
        per[r["method"]][r["episode"]] = r
    episodes = sorted(per[SEEDS[0]])
    seed_means = [np.mean([per[s][e][key] for e in episodes]) for s in SEEDS]
    mean, ci = mean_ci(seed_means)
    success = np.mean([per[s][e]["outcome"] == "success" for s in SEEDS for e in episodes])
    print(f"PTDRL-8: seeds {', '.join(f'{m:.0f}' for m in seed_means)}; mean {mean:.0f} ± {ci:.0f}")
    print(f"PTDRL-8 success (all seeds' runs): {success:.3f}\n")
    print(
        "| method | total reward | success | Δ (method − PTDRL-8) | CI across seeds | paired per-route CI |"
    )
    print("|---|---|---|---|---|---|")
    for name, runs in per.items():
        if name in SEEDS:
            continue
        base = np.array([runs[e][key] for e in episodes])
        diffs = [base.mean() - m for m in seed_means]
        d, d_ci = mean_ci(diffs)
        route = base - np.mean([[per[s][e][key] for e in episodes] for s in SEEDS], 0)
        _, r_ci = mean_ci(route)
        won = np.mean([runs[e]["outcome"] == "success" for e in episodes])
        print(
            f"| {name} | {base.mean():.0f} | {won:.2f} | {d:+.0f} | ± {d_ci:.0f} | ± {r_ci:.0f} |"
        )


if __name__ == "__main__":
    main(*sys.argv[1:3])
