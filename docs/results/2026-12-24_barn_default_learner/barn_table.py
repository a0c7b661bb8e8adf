"""The BARN table of this folder's README from the records beside it: the three tuners of the
default learner (``records_seed<n>.csv``) against Default, every fixed set (from
``../2026-12-23_barn_baselines/records.csv``, whose Default records this checks to be identical
world by world), the switching baselines and the 300k-frame tuners of ``../2026-12-24_barn_tuner``,
on the 50 validation worlds, paired world by world. The table itself is that folder's
``barn_table.py``'s.

    python docs/results/2026-12-24_barn_default_learner/barn_table.py
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
from scipy import stats

HERE = Path(__file__).resolve().parent
SHORT = HERE.parent / "2026-12-24_barn_tuner"  # the 300k-frame learner's three tuners
_spec = importlib.util.spec_from_file_location("barn_tuner_table", SHORT / "barn_table.py")
table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(table)


def welch_half(a: np.ndarray, b: np.ndarray) -> float:
    """Half-width of the 95 % Welch interval of ``mean(a) - mean(b)``."""
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    dof = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    return float(stats.t.ppf(0.975, dof) * np.sqrt(va + vb))


def success(records: list[dict], worlds: list[str]) -> float:
    d = table.by_world(records, "PTDRL-8")
    return float(np.mean([d[w]["outcome"] == "success" for w in worlds]))


def main() -> None:
    seeds, worlds = table.load_seeds(HERE)
    short = [table.read(SHORT / f"records_seed{k}.csv") for k in range(3)]
    tuner = np.array([table.score(r, "PTDRL-8", worlds) for r in seeds])  # [seeds, worlds]
    old = np.array([table.score(r, "PTDRL-8", worlds) for r in short])
    means, old_means = tuner.mean(1), old.mean(1)
    print(
        f"PTDRL-8 per seed {np.round(means, 3).tolist()}, mean {means.mean():.3f} ± "
        f"{table.half(means):.3f}; success per seed {[success(r, worlds) for r in seeds]}"
    )
    print(
        f"300k-frame tuners per seed {np.round(old_means, 3).tolist()}; this - those: "
        f"{means.mean() - old_means.mean():+.3f} ± {welch_half(means, old_means):.3f} (Welch "
        f"across seeds), ± {table.half((tuner - old).mean(0)):.3f} (paired per world)"
    )
    table.print_table(tuner, seeds[0], worlds)


if __name__ == "__main__":
    main()
