"""The before/after tables and figure of run.sh's outputs.

    python docs/results/2026-12-24_throughput_before_after/compare.py [OUT] [--pipeline-after MIN]

Reads OUT (default raw/ beside this script: the outputs quoted in README.md): env_b<B>.txt of benchmarks/env_step_paired.py and
ddqn_<round>_<side>.txt of benchmarks/ddqn_throughput.py; eval_skip.txt beside this script
(benchmarks/eval_skip.py's output) and raw/evalpair/times.txt (eval_pair.sh's wall times).
Prints markdown tables (medians;
ratios within one paired or alternating run) and writes throughput.png beside this script.
"""

from __future__ import annotations

import argparse
import re
import statistics
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).resolve().parent
SIDES = {"before": "before (9a27c34)", "after": "after, encoder auto", "after_fp32": "after, fp32"}


def env_step(path: Path) -> dict:
    """``{"A": env-steps/s, "B": env-steps/s, "ratio": B/A step time}`` of one paired run."""
    text = path.read_text()
    rate = dict(re.findall(r"^([AB]) \(.*\): [\d.]+ ms per step, (\d+) env-steps/s", text, re.M))
    ratio = float(re.search(r"median over \d+ rounds: ([\d.]+)", text).group(1))
    return {"A": int(rate["A"]), "B": int(rate["B"]), "ratio": ratio}


def ddqn_row(path: Path) -> dict:
    """The B = 64 row of one ddqn_throughput.py run and its precision line."""
    text = path.read_text()
    row = re.search(r"^\s*64 \|\s*([\d.]+) \|\s*([\d.]+) \|\s*(\d+) \|\s*(\d+)", text, re.M)
    if row is None:
        raise SystemExit(f"{path}: no B = 64 row (did the benchmark fail?)")
    collect, update, fps, collect_fps = row.groups()
    return {
        "collect_ms": float(collect),
        "update_ms": float(update),
        "fps": int(fps),
        "collect_fps": int(collect_fps),
        "header": text.splitlines()[0],
    }


def eval_skip(path: Path) -> dict[str, dict[bool, list[float]]]:
    """``{method: {skip: [seconds per round]}}`` of benchmarks/eval_skip.py's output (the
    warm-up run excluded)."""
    runs: dict[str, dict[bool, list[float]]] = {}
    text = path.read_text().split("round 1/", 1)[1]
    for name, skip, seconds in re.findall(r"^  (\S+)\s+skip=(True|False)\s+([\d.]+) s", text, re.M):
        runs.setdefault(name, {False: [], True: []})[skip == "True"].append(float(seconds))
    return runs


def eval_pair(path: Path) -> dict[str, list[float]]:
    """``{configuration: [s per round]}`` of eval_pair.sh's ``times.txt``."""
    runs: dict[str, list[float]] = {}
    for name, _, seconds in re.findall(r"^(\w+?)_(\d+) ([\d.]+)$", path.read_text(), re.M):
        runs.setdefault(name, []).append(float(seconds))
    return runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=HERE / "raw")
    args = ap.parse_args()
    env = {b: env_step(args.out / f"env_b{b}.txt") for b in (64, 256)}
    print(
        "| B | before env-steps/s | after env-steps/s | after / before step time (paired median) |"
    )
    print("|---|---|---|---|")
    for b, r in env.items():
        print(f"| {b} | {r['A']:,} | {r['B']:,} | {r['ratio']:.3f} |")
    rounds = sorted({int(p.name.split("_")[1]) for p in args.out.glob("ddqn_*_*.txt")})
    runs = {s: [ddqn_row(args.out / f"ddqn_{r}_{s}.txt") for r in rounds] for s in SIDES}
    print(
        "\n| round | " + " | ".join(f"{v} frames/s (collect-only)" for v in SIDES.values()) + " |"
    )
    print("|---" * (len(SIDES) + 1) + "|")
    for i, r in enumerate(rounds):
        cells = [f"{runs[s][i]['fps']:,} ({runs[s][i]['collect_fps']:,})" for s in SIDES]
        print(f"| {r} | " + " | ".join(cells) + " |")
    med = {s: statistics.median(x["fps"] for x in runs[s]) for s in SIDES}
    print("| median | " + " | ".join(f"{med[s]:,.0f}" for s in SIDES) + " |")
    for s in ("after", "after_fp32"):
        ratios = [a["fps"] / b["fps"] for a, b in zip(runs[s], runs["before"], strict=True)]
        print(
            f"\n{SIDES[s]} / before frames/s, per round: "
            + ", ".join(f"{x:.2f}" for x in ratios)
            + f" (median {statistics.median(ratios):.2f})"
        )
    ratios = [a["fps"] / b["fps"] for a, b in zip(runs["after"], runs["after_fp32"], strict=True)]
    print(
        "auto / fp32 frames/s, per round: "
        + ", ".join(f"{x:.2f}" for x in ratios)
        + f" (median {statistics.median(ratios):.2f})"
    )
    for s in SIDES:
        print(f"{s}: {runs[s][0]['header']}")

    skip = eval_skip(HERE / "eval_skip.txt")
    print("\n| method | skip off, s (rounds) | skip on, s (rounds) | off / on (median of rounds) |")
    print("|---|---|---|---|")
    for name, r in skip.items():
        ratio = statistics.median(a / b for a, b in zip(r[False], r[True], strict=True))
        cells = [", ".join(f"{x:.1f}" for x in r[k]) for k in (False, True)]
        print(f"| {name} | {cells[0]} | {cells[1]} | {ratio:.2f} |")

    pair = eval_pair(HERE / "raw" / "evalpair" / "times.txt")
    base = pair["serial_noskip"]
    print("\n| evaluation | s (rounds) | serial_noskip / it (median of rounds) |")
    print("|---|---|---|")
    for name, r in pair.items():
        ratio = statistics.median(a / b for a, b in zip(base, r, strict=True))
        print(f"| {name} | {', '.join(f'{x:.1f}' for x in r)} | {ratio:.2f} |")

    fig, (ax_env, ax_ddqn, ax_skip, ax_pair) = plt.subplots(1, 4, figsize=(20, 4))
    xs = range(len(env))
    ax_env.bar([x - 0.2 for x in xs], [r["A"] for r in env.values()], 0.4, label=SIDES["before"])
    ax_env.bar([x + 0.2 for x in xs], [r["B"] for r in env.values()], 0.4, label="after")
    ax_env.set_xticks(list(xs), [f"B = {b}" for b in env])
    ax_env.set_ylabel("env-steps/s (median step, paired turns)")
    ax_env.set_title("NavEnv step, 2 threads")
    ax_env.legend()
    for i, s in enumerate(SIDES):
        fps = [x["fps"] for x in runs[s]]
        ax_ddqn.scatter([i] * len(fps), fps, color="k", s=12, zorder=3)
        ax_ddqn.bar(i, med[s], 0.6, color=f"C{i}")
    ax_ddqn.set_xticks(range(len(SIDES)), list(SIDES.values()), fontsize=8)
    ax_ddqn.set_ylabel("frames/s incl. updates (B = 64)")
    ax_ddqn.set_title("DDQN benchmark: bar median, dots rounds")
    for i, r in enumerate(skip.values()):
        for k, (on, label) in enumerate(((False, "skip off"), (True, "skip on"))):
            x = i + (k - 0.5) * 0.4
            ax_skip.bar(
                x, statistics.median(r[on]), 0.4, color=f"C{k}", label=label if i == 0 else None
            )
            ax_skip.scatter([x] * len(r[on]), r[on], color="k", s=12, zorder=3)
    ax_skip.set_xticks(range(len(skip)), list(skip))
    ax_skip.set_ylabel("s per 70-route rollout (1 thread)")
    ax_skip.set_title("70-route rollouts: finished envs skipped?")
    ax_skip.legend()
    for i, r in enumerate(pair.values()):
        ax_pair.bar(i, statistics.median(r), 0.6, color=f"C{i}")
        ax_pair.scatter([i] * len(r), r, color="k", s=12, zorder=3)
    ax_pair.set_xticks(range(len(pair)), [n.replace("_", "\n") for n in pair])
    ax_pair.set_ylabel("s, experiments/evaluate.py (7 methods, 70 routes)")
    ax_pair.set_title("Default evaluation: 2 workers + skip vs serial")
    fig.tight_layout()
    fig.savefig(HERE / "throughput.png", dpi=120)
    print(f"\nwrote {HERE / 'throughput.png'}")


if __name__ == "__main__":
    main()
