"""The AWS hospital, 70 paired routes: the 1 Hz γ 0.98 tuners of `2026-12-24_decision_rate` with
their last weights (that study's `eval_aws.sh`) against the same trainings' best-curve weights
(`eval_aws.sh ddqn` here), and each against the best fixed set. The same trainings evaluated two ways:
the CI across seeds is a t interval of the per-seed differences; beside it the paired per-route
CI. The two evaluations ran the same routes and crowds (Default's records are checked equal
route by route).

    python docs/results/2026-12-24_best_curve_dqn/aws_compare.py \
        /tmp/runs/hz1/eval_aws/results.json /tmp/runs/hz1best_aws/eval/results.json
    # the plain-DQN trainings, both weights in one evaluation (eval_aws.sh dqn here)
    python docs/results/2026-12-24_best_curve_dqn/aws_compare.py \
        /tmp/runs/hz1dqn_aws/eval/results.json /tmp/runs/hz1dqn_aws/eval/results.json dqn
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from ptdrl.evaluation.stats import mean_ci

# the records of a results.json by method and episode: the decision-rate study's reader
_STUDY = Path(__file__).resolve().parent.parent / "2026-12-24_decision_rate" / "aws_compare.py"
_spec = importlib.util.spec_from_file_location("decision_rate_aws_compare", _STUDY)
_decision_rate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_decision_rate)
by_method = _decision_rate.by_method

LAST = tuple(f"PTDRL-8-1Hz-g98-s{i}" for i in range(3))
BEST = tuple(f"PTDRL-8-1Hz-g98best-s{i}" for i in range(3))
NAMES = {  # the policies' names in the evaluations: (last weights, best-curve weights) per seed
    "ddqn": (LAST, BEST),
    "dqn": tuple(tuple(f"PTDRL-8-1Hz-dqn-{w}-s{i}" for i in range(3)) for w in ("last", "best")),
}
KEY = "reward_w1"


def rewards(runs: dict, methods: tuple[str, ...], episodes: list[int]) -> np.ndarray:
    """``[seeds, routes]`` total reward of ``methods`` (one per seed)."""
    return np.array([[runs[m][e][KEY] for e in episodes] for m in methods])


def main(last_path: str, best_path: str, learner: str = "ddqn") -> None:
    last_names, best_names = NAMES[learner]
    last_runs, best_runs = by_method(last_path), by_method(best_path)
    a, b = last_runs["Default"], best_runs["Default"]
    assert all((a[e]["outcome"], a[e]["time_s"]) == (b[e]["outcome"], b[e]["time_s"]) for e in a)
    episodes = sorted(a)
    last = rewards(last_runs, last_names, episodes)
    best = rewards(best_runs, best_names, episodes)
    fixed = rewards(best_runs, ("Best fixed (1)",), episodes)
    print("| weights | per seed | total reward | Δ vs best fixed | CI seeds / routes |")
    print("|---|---|---|---|---|")
    for name, x in (("last", last), ("best curve", best)):
        m, h = mean_ci(x.mean(1))
        d, dh = mean_ci(x.mean(1) - fixed.mean())  # one fixed set: the seeds' spread only
        seeds = ", ".join(f"{v:.0f}" for v in x.mean(1))
        route = mean_ci(x.mean(0) - fixed[0])[1]
        print(f"| {name} | {seeds} | {m:.0f} ± {h:.0f} | {d:+.0f} | ± {dh:.0f} / ± {route:.0f} |")
    d, seed_ci = mean_ci(best.mean(1) - last.mean(1))
    route_ci = mean_ci(best.mean(0) - last.mean(0))[1]
    per_seed = ", ".join(f"{v:+.0f}" for v in best.mean(1) - last.mean(1))
    print(
        f"\nbest curve − last: {d:+.0f} (per seed {per_seed}; ± {seed_ci:.0f} across seeds, "
        f"paired by seed; ± {route_ci:.0f} per route)"
    )
    print(
        f"Best fixed (1): {fixed.mean():.0f}; Default: {np.mean([a[e][KEY] for e in episodes]):.0f}"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
