"""One evaluation of eval_map.sh (the AWS hospital, or another building; methods
PTDRL-<N>-s<seed>): per number of sets, the mean over seeds ± 95 % CI across seeds of total reward
(w = 1), time of successes and success; Δ against Default and the best fixed set (CI across
seeds, paired per-route CI) and against PTDRL-8 (Welch CI across the two sets of seeds, paired
per-route CI of the seeds' means; every method of one evaluation drove the same routes and
crowds).

    python map_table.py <eval_map.sh output folder>
"""

import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

# (the sweep summary's Welch interval: the same CI as its ablation tables)
from ptdrl.evaluation.stats import mean_ci
from ptdrl.evaluation.sweep import _welch_half as welch_ci

TUNER = re.compile(r"PTDRL-(\d+)-s(\d+)$")


def main(folder: Path) -> None:
    reward: dict[str, dict[int, float]] = defaultdict(dict)
    time_s: dict[str, list[float]] = defaultdict(list)
    success: dict[str, list[bool]] = defaultdict(list)
    with (folder / "records.csv").open() as f:
        for row in csv.DictReader(f):
            m = row["method"]
            reward[m][int(row["episode"])] = float(row["reward_w1"])
            success[m].append(row["outcome"] == "success")
            if row["outcome"] == "success":
                time_s[m].append(float(row["time_s"]))
    episodes = sorted(reward["Default"])
    matrix = {m: np.array([r[e] for e in episodes]) for m, r in reward.items()}
    tuners: dict[int, list[str]] = defaultdict(list)
    for m in matrix:
        if hit := TUNER.match(m):
            tuners[int(hit[1])].append(m)
    (best,) = [m for m in matrix if m.startswith("Best fixed")]
    print("| method | seeds | total reward | per seed | time of successes (s) | success |")
    print("|---|---|---|---|---|---|")
    for m in ("Default", best):
        print(
            f"| {m} | | {matrix[m].mean():.1f} | | {np.mean(time_s[m]):.1f} | {np.mean(success[m]):.3f} |"
        )
    for n in sorted(tuners, reverse=True):
        per_seed = np.array([matrix[m].mean() for m in sorted(tuners[n])])
        mean, ci = mean_ci(per_seed)
        t_mean, t_ci = mean_ci([np.mean(time_s[m]) for m in tuners[n]])
        s_mean, s_ci = mean_ci([np.mean(success[m]) for m in tuners[n]])
        seeds = ", ".join(f"{x:.0f}" for x in per_seed)
        print(
            f"| PTDRL-{n} | {len(per_seed)} | {mean:.1f} ± {ci:.1f} | {seeds} | {t_mean:.1f} ± {t_ci:.1f} | {s_mean:.3f} ± {s_ci:.3f} |"
        )
    print()
    print("| comparison | Δ total reward | CI across seeds | paired per-route CI |")
    print("|---|---|---|---|")
    for n in sorted(tuners, reverse=True):
        x = np.stack([matrix[m] for m in sorted(tuners[n])])  # [S, R]
        for ref in ("Default", best):
            d = x - matrix[ref]
            mean, seed_ci = mean_ci(d.mean(1))
            _, route_ci = mean_ci(d.mean(0))
            print(f"| PTDRL-{n} − {ref} | {mean:+.1f} | ± {seed_ci:.1f} | ± {route_ci:.1f} |")
        if n != 8 and 8 in tuners:
            y = np.stack([matrix[m] for m in sorted(tuners[8])])
            mean = x.mean() - y.mean()
            _, route_ci = mean_ci(x.mean(0) - y.mean(0))
            seed_ci = welch_ci(x.mean(1), y.mean(1))
            print(
                f"| PTDRL-{n} − PTDRL-8 | {mean:+.1f} | ± {seed_ci:.1f} (Welch) | ± {route_ci:.1f} |"
            )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
