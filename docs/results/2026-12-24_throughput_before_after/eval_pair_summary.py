"""Summary of ``eval_pair.sh``'s runs: wall time per configuration and round, the ratios to the
serial evaluation without skipping, each method's rollout time from the stage's log, and
whether every run's ``records.csv`` equals the first's.

    python docs/results/2026-12-24_throughput_before_after/eval_pair_summary.py [OUT]

OUT: ``eval_pair.sh``'s output folder (default ``/work/runs/evalpair``)."""

from __future__ import annotations

import re
import statistics
import sys
from pathlib import Path

NAMES = ("after", "serial_noskip", "workers_noskip")
ROLLED = re.compile(r"\[evaluate\] (.+?): (\d+) episodes, (\d+) arrived, ([^,]+), (\d+) s")


def main(out: Path) -> None:
    times: dict[str, float] = {}
    for line in (out / "times.txt").read_text().split("\n"):
        if line.strip():
            run, seconds = line.split()
            times[run] = float(seconds)
    rounds = sorted({int(run.rsplit("_", 1)[1]) for run in times})
    print("wall time of experiments/evaluate.py (s), per round:")
    for name in NAMES:
        values = [times.get(f"{name}_{r}") for r in rounds]
        shown = ", ".join("-" if v is None else f"{v:.1f}" for v in values)
        print(f"  {name:<15} {shown}")
    print("serial_noskip / <name>, per round (median):")
    for name in NAMES:
        ratios = [
            times[f"serial_noskip_{r}"] / times[f"{name}_{r}"]
            for r in rounds
            if f"{name}_{r}" in times and f"serial_noskip_{r}" in times
        ]
        if ratios:
            shown = ", ".join(f"{x:.2f}" for x in ratios)
            print(f"  {name:<15} {shown} ({statistics.median(ratios):.2f})")
    print("per method, s as the log gives it (workers: time since the method was queued):")
    for run in sorted(times):
        log = out / f"{run}.log"
        found = ROLLED.findall(log.read_text()) if log.exists() else []
        print(f"  {run:<17} " + ", ".join(f"{m} {s}" for m, _, _, _, s in found))
    csvs = sorted(out.glob("*/records.csv"))
    if csvs:
        first = csvs[0].read_bytes()
        same = [p.parent.name for p in csvs if p.read_bytes() == first]
        differ = [p.parent.name for p in csvs if p.read_bytes() != first]
        print(f"records.csv equal to {csvs[0].parent.name}'s: {same}; different: {differ}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/work/runs/evalpair"))
