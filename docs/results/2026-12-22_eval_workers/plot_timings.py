"""The figure of this folder's README, from timings.csv (the figures measured there, a row per run).

Run ``python docs/results/2026-12-22_eval_workers/plot_timings.py``; it writes ``timings.png``.
"""

import csv
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).parent
rows = list(csv.DictReader((HERE / "timings.csv").open()))
groups: dict[str, dict[tuple[str, str], list[float]]] = defaultdict(lambda: defaultdict(list))
units = {}
for r in rows:
    groups[r["what"]][(r["setting"], r["condition"])].append(float(r["value"]))
    units[r["what"]] = r["unit"]
fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 4.2))
for ax, (what, runs) in zip(axes, groups.items(), strict=True):
    labels = [f"{s}\n{c}" for s, c in runs]
    means = [sum(v) / len(v) for v in runs.values()]
    bars = ax.bar(range(len(runs)), means, color=["C0", "C1", "C2", "C3"][: len(runs)])
    for i, values in enumerate(runs.values()):  # every run as a dot
        ax.plot([i] * len(values), values, "k.", ms=6)
    ax.bar_label(bars, fmt="%.0f", fontsize=8)
    ax.set_xticks(range(len(runs)), labels, fontsize=7, rotation=20, ha="right")
    ax.set_title(what, fontsize=10)
    ax.set_ylabel(units[what])
fig.suptitle(
    "2-core AMD EPYC VM: before/after (evaluation, baselines) and alone/beside a busy core"
)
fig.tight_layout()
fig.savefig(HERE / "timings.png", dpi=110)
