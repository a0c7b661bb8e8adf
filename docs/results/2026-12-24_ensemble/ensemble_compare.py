"""The ensemble study's tables: five configurations of the 1 Hz learner, 3 training seeds each,
on one world model; per configuration the greedy policy on the mean Q-values of its 3 seeds
(``<config>-ens``, ``run.sh`` here) against its members, on the same 70 routes and crowds
(checked record by record on the Default method wherever the members' records come from).

    python docs/results/2026-12-24_ensemble/ensemble_compare.py train /tmp/runs
    python docs/results/2026-12-24_ensemble/ensemble_compare.py aws /tmp/runs

``train``: the ensembles of ``run.sh train`` (``ens/eval``), the members' records from each
seed's own pipeline evaluation (``PTDRL-8``). ``aws``: the ensembles of ``run.sh aws``
(``ens/eval_aws``), with the dueling and uniform-replay members; the other members' AWS records
from the decision-rate and best-curve studies' evaluations.

Per configuration: the ensemble against the mean of its members route by route (t CI over the
routes), and against the best fixed set. Across the 5 configurations (independent trainings
each): the mean of those differences with a t CI over the configurations.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from ptdrl.evaluation.stats import fmt, mean_ci

CONFIGS = {  # name in run.sh: what the configuration is
    "g99": "Double DQN, γ 0.99",
    "ddqn": "Double DQN, γ 0.98",
    "dqn": "plain DQN, γ 0.98",
    "duel": "dueling, γ 0.98",
    "unif": "uniform replay, γ 0.98",
}
ENSEMBLES = {"train": "ens/eval/results.json", "aws": "ens/eval_aws/results.json"}


def member_records(mode: str, config: str, seed: int) -> tuple[str, str]:
    """(results.json under the runs folder, method name) of a member's records."""
    if mode == "train":
        sweep, first = {"g99": ("hz1", 0), "ddqn": ("hz1dqn", 0), "dqn": ("hz1dqn", 3)}.get(
            config, (f"hz1{config}", 0)
        )
        return f"{sweep}/multirun/{first + seed}/evaluate/results.json", "PTDRL-8"
    if config in ("g99", "ddqn"):
        name = {"g99": "g99", "ddqn": "g98"}[config]
        return "hz1/eval_aws/results.json", f"PTDRL-8-1Hz-{name}-s{seed}"
    if config == "dqn":
        return "hz1dqn_aws/eval/results.json", f"PTDRL-8-1Hz-dqn-last-s{seed}"
    return ENSEMBLES["aws"], f"{config}-s{seed}"


KEY = "reward_w1"


# the records of a results.json by method and episode: the decision-rate study's reader (as the
# best-curve study's aws_compare.py loads it)
_STUDY = Path(__file__).resolve().parent.parent / "2026-12-24_decision_rate" / "aws_compare.py"
_spec = importlib.util.spec_from_file_location("decision_rate_aws_compare", _STUDY)
_decision_rate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_decision_rate)
by_method = _decision_rate.by_method


def same_episodes(a: dict[int, dict], b: dict[int, dict]) -> bool:
    fields = ("outcome", "steps", KEY, "min_human_dist")
    return a.keys() == b.keys() and all(all(a[e][f] == b[e][f] for f in fields) for e in a)


def main(mode: str, runs_dir: str) -> None:
    root = Path(runs_dir)
    runs = by_method(root / ENSEMBLES[mode])
    for c in CONFIGS:
        for k in range(3):
            path, name = member_records(mode, c, k)
            records = by_method(root / path)
            if not same_episodes(records["Default"], runs["Default"]):
                raise SystemExit(f"{path}: other routes or world than {ENSEMBLES[mode]}")
            runs[f"{c}-s{k}"] = records[name]
    print("Default's records of every member's evaluation equal this evaluation's.\n")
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
    for c, what in CONFIGS.items():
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
    print(
        "\n| configuration | time (s): members, ensemble | slow sets 3, 4, 7: members, ensemble |"
    )
    print("|---|---|---|")
    for c, what in CONFIGS.items():
        ms = [f"{c}-s{k}" for k in range(3)]

        def mean_of(field, methods):
            return np.mean([np.mean([runs[m][e][field] for e in episodes]) for m in methods])

        def slow(methods):
            return np.mean([usage(m, i) for m in methods for i in (3, 4, 7)]) * 3

        t_m, t_e = mean_of("time_s", ms), mean_of("time_s", [f"{c}-ens"])
        print(f"| {what} | {t_m:.1f}, {t_e:.1f} | {slow(ms):.3f}, {slow([f'{c}-ens']):.3f} |")
    b_time = np.mean([runs[best][e]["time_s"] for e in episodes])
    print(f"\n{best}: time {b_time:.1f} s")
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
