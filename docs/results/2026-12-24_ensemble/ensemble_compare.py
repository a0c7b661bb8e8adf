"""The ensemble study's tables: five configurations of the 1 Hz learner, 3 training seeds each,
on one world model; per configuration the greedy policy on the mean Q-values of its 3 seeds
(``<config>-ens``, ``run.sh`` here) against its members (``PTDRL-8`` in each seed's own pipeline
evaluation: the same 70 routes and crowds, checked record by record on the Default method).

    python docs/results/2026-12-24_ensemble/ensemble_compare.py /tmp/runs/ens/eval/results.json \
        /tmp/runs

Per configuration: the ensemble against the mean of its members route by route (t CI over the
routes), and against the best fixed set. Across the 5 configurations (independent trainings
each): the mean of those differences with a t CI over the configurations.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ptdrl.evaluation.stats import fmt, mean_ci

CONFIGS = {  # name in run.sh: (what it is, its sweep under the runs folder, the sweep's jobs)
    "g99": ("Double DQN, γ 0.99", "hz1", (0, 1, 2)),
    "ddqn": ("Double DQN, γ 0.98", "hz1dqn", (0, 1, 2)),
    "dqn": ("plain DQN, γ 0.98", "hz1dqn", (3, 4, 5)),
    "duel": ("dueling, γ 0.98", "hz1duel", (0, 1, 2)),
    "unif": ("uniform replay, γ 0.98", "hz1unif", (0, 1, 2)),
}
KEY = "reward_w1"


def by_method(path: Path) -> dict[str, dict[int, dict]]:
    out: dict[str, dict[int, dict]] = {}
    for r in json.load(open(path)):
        out.setdefault(r["method"], {})[r["episode"]] = r
    return out


def same_episodes(a: dict[int, dict], b: dict[int, dict]) -> bool:
    fields = ("outcome", "steps", KEY, "min_human_dist")
    return a.keys() == b.keys() and all(all(a[e][f] == b[e][f] for f in fields) for e in a)


def main(path: str, runs_dir: str) -> None:
    runs = by_method(Path(path))
    for c, (_, sweep, jobs) in CONFIGS.items():
        for k, job in enumerate(jobs):
            member = by_method(
                Path(runs_dir) / sweep / "multirun" / str(job) / "evaluate" / "results.json"
            )
            if not same_episodes(member["Default"], runs["Default"]):
                raise SystemExit(f"{sweep} job {job}: other routes or world than {path}")
            runs[f"{c}-s{k}"] = member["PTDRL-8"]
    print("Default's records of all 15 member evaluations equal this evaluation's.\n")
    episodes = sorted(runs["Default"])
    best = next(m for m in runs if m.startswith("Best fixed"))

    def reward(method: str) -> np.ndarray:
        return np.array([runs[method][e][KEY] for e in episodes])

    def usage(method: str, index: int) -> float:  # mean share of steps with the set in force
        return float(np.mean([runs[method][e]["set_usage"][index] for e in episodes]))

    base = {m: reward(m).mean() for m in runs if m.split("-")[0] not in CONFIGS}
    print("| baseline | total reward (w = 1) |\n|---|---|")
    for m, v in sorted(base.items(), key=lambda kv: -kv[1]):
        print(f"| {m} | {v:.0f} |")
    print()
    print(
        "| configuration | seeds 0, 1, 2 | members' mean | ensemble | ensemble − members' mean "
        "(per route) | ensemble − best fixed (per route) | ensemble's set-1 share |"
    )
    print("|---|---|---|---|---|---|---|")
    gains, vs_best, members_vs_best = [], [], []
    b = reward(best)
    for c, (what, _, _) in CONFIGS.items():
        members = np.stack([reward(f"{c}-s{k}") for k in range(3)])
        ens = reward(f"{c}-ens")
        gain = mean_ci(ens - members.mean(0))
        over = mean_ci(ens - b)
        gains.append(gain[0])
        vs_best.append(over[0])
        members_vs_best.append(float((members.mean(0) - b).mean()))
        seeds = ", ".join(f"{x:.0f}" for x in members.mean(1))
        print(
            f"| {what} | {seeds} | {members.mean():.0f} | {ens.mean():.0f} | {fmt(*gain, 0)} | "
            f"{fmt(*over, 0)} | {usage(f'{c}-ens', 1):.2f} |"
        )
    print()
    print(f"Across the {len(CONFIGS)} configurations (t CI over them):")
    print(f"- ensemble − members' mean: {fmt(*mean_ci(gains), 0)}")
    print(f"- ensemble − best fixed ({b.mean():.0f}): {fmt(*mean_ci(vs_best), 0)}")
    print(f"- members − best fixed: {fmt(*mean_ci(members_vs_best), 0)}")
    outcomes = {
        m: (
            np.mean([runs[m][e]["outcome"] == "success" for e in episodes]),
            np.mean([runs[m][e]["outcome"] == "collision" for e in episodes]),
        )
        for m in runs
    }
    print("\n| method | success | collision |\n|---|---|---|")
    for m, (s, k) in outcomes.items():
        print(f"| {m} | {s:.2f} | {k:.2f} |")


if __name__ == "__main__":
    main(*sys.argv[1:])
