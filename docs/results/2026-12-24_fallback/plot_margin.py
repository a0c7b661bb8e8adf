"""margin.png: each policy's mean total reward minus the best fixed set's, against the fallback
margin, on the training routes (seed 1, 20 routes: the selection) and the test routes (seed
4321, 70 routes). Reads the records beside this file.

    python docs/results/2026-12-24_fallback/plot_margin.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

HERE = Path(__file__).resolve().parent
BEST = "Best fixed (1)"
MARGINS = [0, 5, 10, 20, 40, 80]
INF_X = 160  # where "inf" (the best fixed set itself) sits on the log-like axis


def rewards(path: Path) -> dict[str, np.ndarray]:
    rows = list(csv.DictReader(path.open()))
    out: dict[str, list[tuple[int, float]]] = {}
    for r in rows:
        out.setdefault(r["method"], []).append((int(float(r["episode"])), float(r["reward_w1"])))
    return {m: np.array([v for _, v in sorted(x)]) for m, x in out.items()}


def main() -> None:
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    test = rewards(HERE / "records_test.csv")
    for seed in range(3):
        sel = rewards(HERE / f"records_select_seed{seed}.csv")
        gain = [float((sel[f"m{m}"] - sel[BEST]).mean()) for m in MARGINS] + [0.0]
        xs = [m if m else 2 for m in MARGINS] + [INF_X]
        ax.plot(xs, gain, "o-", color=f"C{seed}", lw=1, label=f"seed {seed}, training routes")
        greedy = rewards(HERE / f"records_greedy_seed{seed}.csv")["PTDRL-8"]
        tx = [2, 40, 80, INF_X]
        ty = [float((greedy - test[BEST]).mean())]
        ty += [float((test[f"s{seed}_m{m}"] - test[BEST]).mean()) for m in (40, 80)] + [0.0]
        ax.plot(
            tx, ty, "s--", color=f"C{seed}", lw=1, mfc="white", label=f"seed {seed}, test routes"
        )
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xticks([2, 5, 10, 20, 40, 80, INF_X], ["0", "5", "10", "20", "40", "80", "inf"])
    ax.set_xlabel("fallback margin (Q units); inf: the best fixed set (1) itself")
    ax.set_ylabel("mean total reward − best fixed set's")
    ax.set_title("PTDRL-8 (1 Hz) keeping set 1 unless its Q-argmax wins by the margin", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(HERE / "margin.png", dpi=120)


if __name__ == "__main__":
    main()
