"""The tables of one evaluation folder that holds several PTDRL seeds (``evaluate.ptdrl`` entries
named ``PTDRL-8 s<seed>``): per method the mean total reward (w = 1), success, collisions and time;
PTDRL's as the mean over seeds ± 95 % CI across seeds; per baseline, baseline − PTDRL with the CI
across seeds and the paired per-route CI of the seeds' mean.

    python docs/results/2026-12-22_learner/seed_table.py <evaluate run folder> ...
"""

import csv
import statistics as st
import sys
from collections import defaultdict

import numpy as np

from ptdrl.evaluation.stats import mean_ci as ci  # mean and t-CI half-width

for folder in sys.argv[1:]:
    rows = list(csv.DictReader(open(folder + "/records.csv")))
    by = defaultdict(dict)
    for r in rows:
        by[r["method"]][int(r["episode"])] = r
    seeds = sorted(m for m in by if m.startswith("PTDRL"))
    base = [m for m in by if not m.startswith("PTDRL")]
    eps = sorted(by[seeds[0]])
    print(
        f"\n{folder}\n\n| method | total reward (w=1) | success | collision | time of successes (s) |\n|---|---|---|---|---|"
    )

    def line(name, recs):
        rew = [float(r["reward_w1"]) for r in recs]
        succ = [r["outcome"] == "success" for r in recs]
        coll = [r["outcome"] == "collision" for r in recs]
        t = [float(r["time_s"]) for r in recs if r["outcome"] == "success"]
        return st.mean(rew), st.mean(succ), st.mean(coll), st.mean(t)

    for m in base:
        r, s, c, t = line(m, [by[m][e] for e in eps])
        print(f"| {m} | {r:.1f} | {s:.3f} | {c:.3f} | {t:.1f} |")
    per_seed = [line(m, [by[m][e] for e in eps]) for m in seeds]
    mr, hr = ci([p[0] for p in per_seed])
    ms, hs = ci([p[1] for p in per_seed])
    mc, hc = ci([p[2] for p in per_seed])
    mt, ht = ci([p[3] for p in per_seed])
    print(
        f"| PTDRL-8 ({len(seeds)} seeds: {', '.join(f'{p[0]:.0f}' for p in per_seed)}) | {mr:.1f} ± {hr:.1f} | {ms:.3f} ± {hs:.3f} | {mc:.3f} ± {hc:.3f} | {mt:.1f} ± {ht:.1f} |"
    )
    print(
        "\n| comparison | Δ total reward | CI across seeds | paired per-route CI |\n|---|---|---|---|"
    )
    for m in base:
        b = np.array([float(by[m][e]["reward_w1"]) for e in eps])
        p = np.array([[float(by[s][e]["reward_w1"]) for e in eps] for s in seeds])  # [S, E]
        d_seed = b.mean() - p.mean(1)
        d_route = b - p.mean(0)
        print(
            f"| {m} − PTDRL-8 | {d_seed.mean():+.1f} | ± {ci(d_seed)[1]:.1f} | ± {ci(d_route)[1]:.1f} |"
        )
