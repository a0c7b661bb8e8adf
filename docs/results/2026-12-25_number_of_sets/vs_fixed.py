"""Each configuration's PTDRL tuners against fixed sets rolled out in another evaluation on the
same routes: Δ total reward (w = 1) = PTDRL-N − fixed, the mean over seeds, its 95 % CI across
seeds and the paired per-route CI (as ptdrl.evaluation.sweep.paired_over_seeds).

    python vs_fixed.py <multirun folder> <evaluation folder with the fixed sets' records.csv>
"""

import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ptdrl.evaluation.stats import mean_ci


def rewards(records: Path) -> dict[str, dict[int, float]]:
    """Total reward (w = 1) per method and episode."""
    out: dict[str, dict[int, float]] = defaultdict(dict)
    with records.open() as f:
        for row in csv.DictReader(f):
            out[row["method"]][int(row["episode"])] = float(row["reward_w1"])
    return out


def main(sweep: Path, fixed_eval: Path) -> None:
    fixed = rewards(fixed_eval / "records.csv")
    by_config: dict[str, list[dict[int, float]]] = defaultdict(list)
    for job in sorted(sweep.glob("[0-9]*"), key=lambda p: int(p.name)):
        own = rewards(job / "evaluate" / "records.csv")
        # the same routes and crowds: the job's best fixed set scored, route by route, what that
        # set scored in the other evaluation
        (best,) = [m for m in own if m.startswith("Best fixed (")]
        if own[best] != fixed[f"set {best[len('Best fixed (') : -1]}"]:
            raise SystemExit(f"{job}: {best} differs from {fixed_eval}'s: not the same routes")
        (name,) = [m for m in own if m.startswith("PTDRL")]
        by_config[name].append(own[name])
    for name, seeds in by_config.items():
        for other, ref in sorted(fixed.items()):
            episodes = sorted(ref)
            x = np.array([[s[e] - ref[e] for e in episodes] for s in seeds])  # [S, R]
            mean, seed_ci = mean_ci(x.mean(1))
            _, route_ci = mean_ci(x.mean(0))
            print(
                f"| {name} − {other} | {len(seeds)} | {mean:+.1f} | ± {seed_ci:.1f} | ± {route_ci:.1f} |"
            )


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
