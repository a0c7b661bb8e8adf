"""The BARN table of this folder's README from the records beside it: the three tuners of the
default learner (``records_seed<n>.csv``) against Default, every fixed set (from
``../2026-12-23_barn_baselines/records.csv``, whose Default records this checks to be identical
world by world), the switching baselines and the 300k-frame tuners of ``../2026-12-24_barn_tuner``,
on the 50 validation worlds, paired world by world.

    python docs/results/2026-12-24_barn_default_learner/barn_table.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from scipy import stats

HERE = Path(__file__).resolve().parent
FIXED = HERE.parent / "2026-12-23_barn_baselines" / "records.csv"
SHORT = HERE.parent / "2026-12-24_barn_tuner"  # the 300k-frame learner's three tuners


def read(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def half(x: np.ndarray) -> float:
    """Half-width of the 95 % t interval of the mean of ``x``."""
    return float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def welch_half(a: np.ndarray, b: np.ndarray) -> float:
    """Half-width of the 95 % Welch interval of ``mean(a) - mean(b)``."""
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    dof = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    return float(stats.t.ppf(0.975, dof) * np.sqrt(va + vb))


def by_world(records: list[dict], method: str) -> dict[str, dict]:
    return {r["map"]: r for r in records if r["method"] == method}


def main() -> None:
    seeds = [read(HERE / f"records_seed{k}.csv") for k in range(3)]
    short = [read(SHORT / f"records_seed{k}.csv") for k in range(3)]
    fixed = read(FIXED)
    worlds = sorted(by_world(seeds[0], "Default"), key=lambda w: int(w.split("_")[1]))
    for k, records in enumerate(seeds):
        a, b = by_world(records, "Default"), by_world(fixed, "Default")
        same = all(
            (a[w]["outcome"], a[w]["steps"]) == (b[w]["outcome"], b[w]["steps"]) for w in worlds
        )
        print(f"seed {k}: Default's records equal 2026-12-23's on all {len(worlds)} worlds: {same}")

    def score(records: list[dict], method: str) -> np.ndarray:
        d = by_world(records, method)
        return np.array([float(d[w]["barn_score"]) for w in worlds])

    def success(records: list[dict], method: str) -> float:
        d = by_world(records, method)
        return float(np.mean([d[w]["outcome"] == "success" for w in worlds]))

    tuner = np.array([score(r, "PTDRL-8") for r in seeds])  # [seeds, worlds]
    old = np.array([score(r, "PTDRL-8") for r in short])
    means, old_means = tuner.mean(1), old.mean(1)
    print(
        f"PTDRL-8 per seed {np.round(means, 3).tolist()}, mean {means.mean():.3f} ± "
        f"{half(means):.3f}; success per seed {[success(r, 'PTDRL-8') for r in seeds]}"
    )
    print(
        f"300k-frame tuners per seed {np.round(old_means, 3).tolist()}; this - those: "
        f"{means.mean() - old_means.mean():+.3f} ± {welch_half(means, old_means):.3f} (Welch "
        f"across seeds), ± {half((tuner - old).mean(0)):.3f} (paired per world)"
    )
    others = {m: score(seeds[0], m) for m in dict.fromkeys(r["method"] for r in seeds[0])}
    others.pop("PTDRL-8")
    others |= {
        m: score(fixed, m)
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


if __name__ == "__main__":
    main()
