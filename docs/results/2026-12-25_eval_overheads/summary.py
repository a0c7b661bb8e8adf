"""Summary of eval_trees.sh runs: wall seconds per run, per round the ratios against the run
named by --reference, their medians, and whether every run's records.csv is byte-identical.

    python docs/results/2026-12-25_eval_overheads/summary.py OUT [--reference serial_noskip]
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="eval_trees.sh's OUT folder")
    ap.add_argument("--reference", default="serial_noskip")
    args = ap.parse_args()
    times: dict[str, dict[int, float]] = defaultdict(dict)
    for row in (args.out / "times.txt").read_text().splitlines():
        run, seconds = row.split()
        name, _, round_ = run.rpartition("_")
        times[name][int(round_)] = float(seconds)
    rounds = sorted(set.intersection(*(set(r) for r in times.values())))
    print(f"{'run':16s}" + "".join(f"  round {r:d}" for r in rounds) + "   median")
    for name, by_round in times.items():
        cells = "".join(f"  {by_round[r]:7.1f}" for r in rounds)
        print(f"{name:16s}{cells}  {statistics.median(by_round[r] for r in rounds):7.1f}")
    ref = times[args.reference]
    for name, by_round in times.items():
        if name == args.reference:
            continue
        ratios = [ref[r] / by_round[r] for r in rounds]
        cells = ", ".join(f"{x:.2f}" for x in ratios)
        print(f"{args.reference} / {name}: {cells} (median {statistics.median(ratios):.2f})")
    csvs = sorted(args.out.glob("*/records.csv"))
    first = csvs[0].read_bytes()
    same = all(c.read_bytes() == first for c in csvs)
    print(f"records.csv of {len(csvs)} runs byte-identical: {same}")


if __name__ == "__main__":
    main()
