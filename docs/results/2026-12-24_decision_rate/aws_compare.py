"""PTDRL-8 at 10 Hz (the 2026-12-23_g998_800k policies) against the two 1 Hz variants of this
study in the AWS hospital, 70 paired routes, and each against the best fixed set: seed means,
the difference with its Welch CI across seeds and the paired per-route CI
(:func:`ptdrl.evaluation.sweep.difference_over_seeds`). The two evaluations ran the same routes
and crowds (Default's records are checked equal route by route).

    python docs/results/2026-12-24_decision_rate/aws_compare.py \
        /tmp/runs/g998/eval_map_aws_hospital/results.json /tmp/runs/hz1/eval_aws/results.json
"""

from __future__ import annotations

import json
import sys

import numpy as np

from ptdrl.evaluation.stats import mean_ci
from ptdrl.evaluation.sweep import difference_over_seeds

STUDIES = {
    "10 Hz, γ 0.998 (g998_800k)": ("PTDRL-8-s0", "PTDRL-8-s1", "PTDRL-8-s2"),
    "1 Hz, γ 0.99 per decision": tuple(f"PTDRL-8-1Hz-g99-s{i}" for i in range(3)),
    "1 Hz, γ 0.98 per decision": tuple(f"PTDRL-8-1Hz-g98-s{i}" for i in range(3)),
}
KEY = "reward_w1"


def by_method(path: str) -> dict[str, dict[int, dict]]:
    out: dict[str, dict[int, dict]] = {}
    for r in json.load(open(path)):
        out.setdefault(r["method"], {})[r["episode"]] = r
    return out


def main(*paths: str) -> None:
    runs = {}
    for path in paths:
        runs.update(by_method(path))
    a, b = (by_method(p)["Default"] for p in paths[:2])
    assert all((a[e]["outcome"], a[e]["time_s"]) == (b[e]["outcome"], b[e]["time_s"]) for e in a)
    episodes = sorted(a)
    arr = {
        name: np.array([[runs[m][e][KEY] for e in episodes] for m in methods])
        for name, methods in STUDIES.items()
    }
    best = np.array([[runs["Best fixed (1)"][e][KEY] for e in episodes]])
    ref = next(iter(arr.values()))
    print(
        "| policy | seeds | total reward | Δ vs 10 Hz | CI seeds / routes | Δ vs best fixed | CI seeds / routes |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, x in arr.items():
        m, h = mean_ci(x.mean(1))
        d = difference_over_seeds(ref, x)
        f = difference_over_seeds(best, x)  # one "seed" of a fixed set: route CI only
        seeds = ", ".join(f"{v:.0f}" for v in x.mean(1))
        vs10 = "(reference)" if x is ref else f"{d['delta']:+.0f}"
        ci10 = "" if x is ref else f"± {d['seed_ci']:.0f} / ± {d['route_ci']:.0f}"
        print(
            f"| {name} | {seeds} | {m:.0f} ± {h:.0f} | {vs10} | {ci10} | {f['delta']:+.0f} "
            f"| ± {h:.0f} / ± {f['route_ci']:.0f} |"
        )
    print(
        f"\nBest fixed (1): {best.mean():.0f}; Default: {np.mean([a[e][KEY] for e in episodes]):.0f}"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
