"""The generalisation curve of issue 18 (item 8): tuners trained on 1, 4 and 16 procedural
buildings (3 training seeds each), scored in the training building (building 0, which every pool
holds), in two unseen procedural buildings (seeds 3 and 17, in no pool) and in the AWS
hospital. Per map and number of buildings: the mean over seeds ± 95 % CI across seeds of total reward (w = 1), time of
successes and success; Δ against the best fixed set and Default (CI across seeds, paired per-route
CI), and against every smaller pool (Welch CI across the two sets of seeds, paired per-route CI of
the seeds' means). Every method of one map drove the same 70 routes and crowds (seed 4321); the
baselines' rows of the folders read for one map are checked to be equal route by route. Writes
curve.md and curve.png into <out>.

    python curve.py <out> training=<job evaluate folders,...> unseen=<eval folders,...> \
        unseen17=<...> aws=<...> jobs=<pipeline job folders,...>

A job's evaluate folder holds one tuner, "PTDRL-8", named here from its job's overrides
(map.pool: the number of maps; ddqn.seed); an eval_map.sh folder holds PTDRL-8-b<N>-s<seed>
(or PTDRL-8-s<seed>: the number-of-sets study's one-building tuners).
"""

import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import yaml

from ptdrl.evaluation.stats import mean_ci
from ptdrl.evaluation.sweep import _welch_half as welch_ci

NAMED = re.compile(r"PTDRL-8(?:-b(\d+))?-s(\d+)$")
BASELINES = ("Default", "Best fixed (1)")
MAPS = {
    "training": "training building (0)",
    "unseen": "unseen building (3)",
    "unseen17": "unseen building (17)",
    "aws": "AWS hospital",
}


def job_tuner(folder: Path) -> tuple[int, int]:
    """(buildings, seed) of a pipeline job's evaluate folder, from the job's overrides."""
    job = folder.parent
    overrides = yaml.safe_load((job / ".hydra" / "overrides.yaml").read_text())
    pool = [o for o in overrides if o.startswith("map.pool=")]
    seed = [int(o.split("=")[1]) for o in overrides if o.startswith("ddqn.seed=")]
    return (pool[0].count("seed:") if pool else 1), (seed[0] if seed else 0)


def read(folders: list[Path]) -> tuple[dict, dict]:
    """Per (buildings, seed) and per baseline: {route: (reward, success, time)}."""
    tuners, baselines = {}, defaultdict(dict)
    for folder in folders:
        with (folder / "records.csv").open() as f:
            rows = list(csv.DictReader(f))
        for row in rows:
            m = row["method"]
            rec = (float(row["reward_w1"]), row["outcome"] == "success", float(row["time_s"]))
            route = int(row["episode"])
            if m in BASELINES:
                old = baselines[m].setdefault(route, rec)
                assert old == rec, f"{folder}: {m} route {route} differs from another folder's"
                continue
            if m == "PTDRL-8":
                key = job_tuner(folder)
            elif hit := NAMED.match(m):
                key = (int(hit[1] or 1), int(hit[2]))
            else:
                continue
            tuners.setdefault(key, {})[route] = rec
    return tuners, baselines


def table(name: str, tuners: dict, baselines: dict) -> tuple[list[str], dict]:
    routes = sorted(baselines["Default"])
    value = {m: np.array([r[k][0] for k in routes]) for m, r in baselines.items()}
    lines = [
        f"### {MAPS[name]}, {len(routes)} paired routes",
        "",
        "| method | seeds | total reward | per seed | time of successes (s) | success |",
        "|---|---|---|---|---|---|",
    ]
    for m, r in baselines.items():
        t = np.mean([r[k][2] for k in routes if r[k][1]])
        s = np.mean([r[k][1] for k in routes])
        lines.append(f"| {m} | | {value[m].mean():.0f} | | {t:.1f} | {s:.3f} |")
    by_n = defaultdict(dict)
    for (n, seed), r in tuners.items():
        by_n[n][seed] = r
    curve = {}
    for n in sorted(by_n):
        seeds = sorted(by_n[n])
        x = np.stack([[by_n[n][s][k][0] for k in routes] for s in seeds])  # [S, R]
        mean, ci = mean_ci(x.mean(1))
        t = [np.mean([by_n[n][s][k][2] for k in routes if by_n[n][s][k][1]]) for s in seeds]
        ok = [np.mean([by_n[n][s][k][1] for k in routes]) for s in seeds]
        t_mean, t_ci = mean_ci(t)
        s_mean, s_ci = mean_ci(ok)
        per = ", ".join(f"{v:.0f}" for v in x.mean(1))
        lines.append(
            f"| PTDRL-8, {n} building{'s' if n > 1 else ''} | {len(seeds)} | {mean:.0f} ± {ci:.0f} "
            f"| {per} | {t_mean:.1f} ± {t_ci:.1f} | {s_mean:.3f} ± {s_ci:.3f} |"
        )
        curve[n] = (mean, ci, x)
    lines += ["", "| comparison | Δ total reward | CI across seeds | paired per-route CI |"]
    lines.append("|---|---|---|---|")
    for n, (_, _, x) in curve.items():
        for ref in reversed(BASELINES):
            d = x - value[ref]
            mean, seed_ci = mean_ci(d.mean(1))
            _, route_ci = mean_ci(d.mean(0))
            lines.append(f"| {n} − {ref} | {mean:+.0f} | ± {seed_ci:.0f} | ± {route_ci:.0f} |")
        for m in (m for m in curve if m < n):  # against every smaller pool
            y = curve[m][2]
            _, route_ci = mean_ci(x.mean(0) - y.mean(0))
            lines.append(
                f"| {n} − {m} building{'s' if m > 1 else ''} | {x.mean() - y.mean():+.0f} | "
                f"± {welch_ci(x.mean(1), y.mean(1)):.0f} (Welch) | ± {route_ci:.0f} |"
            )
    return [*lines, ""], {"curve": curve, "baselines": {m: v.mean() for m, v in value.items()}}


def learning_curves(ax, jobs: list[Path]) -> list[str]:
    """Each job's greedy curve (ddqn/greedy.csv: the greedy tuner on the DDQN stage's held-out
    routes in building 0), the mean over seeds per number of buildings; rows for curve.md."""
    by_n = defaultdict(list)
    for job in jobs:
        n, _ = job_tuner(job / "evaluate")
        with (job / "ddqn" / "greedy.csv").open() as f:
            rows = list(csv.DictReader(f))
        by_n[n].append({int(r["frames"]): float(r["reward"]) for r in rows})
    lines = ["### Greedy learning curves (held-out curve routes in building 0)", ""]
    lines += ["| buildings | seeds | mean greedy reward per route, by training frames |"]
    lines += ["|---|---|---|"]
    for (n, curves), c in zip(sorted(by_n.items()), ("C7", "C0", "C4"), strict=False):
        frames = sorted(set.intersection(*(set(x) for x in curves)))
        mean = [np.mean([x[f] for x in curves]) for f in frames]
        for x in curves:
            ax.plot(frames, [x[f] for f in frames], color=c, alpha=0.3, lw=0.8)
        ax.plot(frames, mean, "-o", color=c, label=f"{n} building{'s' if n > 1 else ''}")
        points = ", ".join(f"{f // 1000}k: {m:.0f}" for f, m in zip(frames, mean, strict=True))
        lines.append(f"| {n} | {len(curves)} | {points} |")
    ax.set_xlabel("training frames")
    ax.set_title("greedy curve, building 0")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return [*lines, ""]


def main(out: Path, sources: dict[str, list[Path]], jobs: list[Path]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Generalisation curve: total reward (w = 1) by number of training buildings", ""]
    panels = len(sources) + bool(jobs)
    fig, axes = plt.subplots(1, panels, figsize=(4.2 * panels, 3.6), squeeze=False)
    if jobs:
        md += learning_curves(axes[0][-1], jobs)
    for ax, (name, folders) in zip(axes[0], sources.items(), strict=False):
        lines, got = table(name, *read(folders))
        md += lines
        ns = sorted(got["curve"])
        means = [got["curve"][n][0] for n in ns]
        cis = [got["curve"][n][1] for n in ns]
        for n in ns:  # each seed
            ax.plot(
                [n] * len(got["curve"][n][2]), got["curve"][n][2].mean(1), "o", color="0.6", ms=4
            )
        ax.errorbar(
            ns,
            means,
            yerr=cis,
            fmt="-o",
            color="C0",
            capsize=4,
            label="PTDRL-8 (mean ± 95 % CI, seeds)",
        )
        for (m, v), c in zip(got["baselines"].items(), ("C3", "C2"), strict=True):
            ax.axhline(v, color=c, ls="--", label=m)
        ax.set_xscale("log", base=2)
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.set_xlabel("training buildings")
        ax.set_title(MAPS[name])
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("total reward per route (w = 1)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "curve.png", dpi=120)
    (out / "curve.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    args = {k: [Path(p) for p in v.split(",")] for k, v in (a.split("=", 1) for a in sys.argv[2:])}
    main(Path(sys.argv[1]), {k: v for k, v in args.items() if k != "jobs"}, args.get("jobs", []))
