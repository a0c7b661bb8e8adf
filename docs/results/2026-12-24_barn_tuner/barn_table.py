"""The BARN table of this folder's README from the records beside it: the three BARN-trained
tuners (``records_seed<n>.csv``) against Default, every fixed set (from
``../2026-12-23_barn_baselines/records.csv``, whose Default records this checks to be identical
world by world) and the switching baselines, on the 50 validation worlds, paired world by world.

    python docs/results/2026-12-24_barn_tuner/barn_table.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from scipy import stats

HERE = Path(__file__).resolve().parent
FIXED = HERE.parent / "2026-12-23_barn_baselines" / "records.csv"


def read(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def half(x: np.ndarray) -> float:
    """Half-width of the 95 % t interval of the mean of ``x``."""
    return float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def by_world(records: list[dict], method: str) -> dict[str, dict]:
    return {r["map"]: r for r in records if r["method"] == method}


def load_seeds(folder: Path) -> tuple[list[list[dict]], list[str]]:
    """The three evaluations ``records_seed<n>.csv`` of ``folder`` and their worlds (natural
    order), after checking that each one's Default records equal those of ``FIXED``."""
    seeds = [read(folder / f"records_seed{k}.csv") for k in range(3)]
    fixed = read(FIXED)
    worlds = sorted(by_world(seeds[0], "Default"), key=lambda w: int(w.split("_")[1]))
    for k, records in enumerate(seeds):
        a, b = by_world(records, "Default"), by_world(fixed, "Default")
        same = all(
            (a[w]["outcome"], a[w]["steps"]) == (b[w]["outcome"], b[w]["steps"]) for w in worlds
        )
        print(f"seed {k}: Default's records equal 2026-12-23's on all {len(worlds)} worlds: {same}")
    return seeds, worlds


def score(records: list[dict], method: str, worlds: list[str]) -> np.ndarray:
    """``method``'s BARN score on each of ``worlds``."""
    d = by_world(records, method)
    return np.array([float(d[w]["barn_score"]) for w in worlds])


def print_table(tuner: np.ndarray, records: list[dict], worlds: list[str]) -> None:
    """The markdown table: every other method of ``records`` (one evaluation), every fixed set
    of ``FIXED`` and the hindsight best set per world, each against ``tuner`` [seeds, worlds]."""
    fixed = read(FIXED)
    others = {m: score(records, m, worlds) for m in dict.fromkeys(r["method"] for r in records)}
    others.pop("PTDRL-8")
    others |= {
        m: score(fixed, m, worlds)
        for m in dict.fromkeys(r["method"] for r in fixed)
        if m.startswith("set ")
    }
    every = np.array([others[f"set {i}"] for i in range(8)] + [others["Default"]])
    others["hindsight best set per world"] = every.max(0)
    print(
        "| method | BARN score | × Default | PTDRL-8 − it | CI across seeds | paired per-world CI |"
    )
    print("|---|---|---|---|---|---|")
    for name, v in others.items():
        d = tuner - v
        print(
            f"| {name} | {v.mean():.3f} ± {half(v):.3f} | {v.mean() / others['Default'].mean():.2f} "
            f"| {d.mean():+.3f} | ± {half(d.mean(1)):.3f} | ± {half(d.mean(0)):.3f} |"
        )


def main() -> None:
    seeds, worlds = load_seeds(HERE)
    tuner = np.array([score(r, "PTDRL-8", worlds) for r in seeds])  # [seeds, worlds]
    means = tuner.mean(1)
    print(
        f"PTDRL-8 per seed {np.round(means, 3).tolist()}, mean {means.mean():.3f} ± {half(means):.3f}"
    )
    print_table(tuner, seeds[0], worlds)


if __name__ == "__main__":
    main()
