"""The paired comparison of dwa.local_goal=free (before) and reachable (after) behind README.md:
per map and set, success, collisions, time of successes and the per-route paired reward
difference (mean ± 95 % t CI, p). Reads ab/<mode>/<map>/episodes.csv; writes ab.md.

    python docs/results/2026-12-23_real_maps/compare_local_goal.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from scipy import stats

HERE = Path(__file__).resolve().parent
MAPS = ("willow", "avz5floor_open", "brsu-c069", "hospital")


def load(mode: str, name: str) -> list[dict]:
    with (HERE / "ab" / mode / name / "episodes.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def main() -> None:
    head = "| map | set | success (free → reachable) | collisions | time of successes (s) |"
    head += " reward w=1, reachable − free (paired, ± 95 % CI) | p |"
    lines = [head, "|---|---|---|---|---|---|---|"]
    for name in MAPS:
        before, after = load("free", name), load("reachable", name)
        for s in dict.fromkeys(r["method"] for r in before):
            a = [r for r in before if r["method"] == s]
            b = [r for r in after if r["method"] == s]
            assert len(a) == len(b), f"{name}/{s}: unpaired"
            d = np.array(
                [float(y["reward_w1"]) - float(x["reward_w1"]) for x, y in zip(a, b, strict=True)]
            )
            half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))
            p = stats.ttest_1samp(d, 0.0).pvalue

            def rate(rs: list[dict], outcome: str) -> float:
                return sum(r["outcome"] == outcome for r in rs) / len(rs)

            def t_ok(rs: list[dict]) -> float:
                return float(np.mean([float(r["time_s"]) for r in rs if r["outcome"] == "success"]))

            lines.append(
                f"| {name} | {s} | {rate(a, 'success'):.3f} → {rate(b, 'success'):.3f} "
                f"| {rate(a, 'collision'):.3f} → {rate(b, 'collision'):.3f} "
                f"| {t_ok(a):.1f} → {t_ok(b):.1f} | {d.mean():+.1f} ± {half:.1f} | {p:.3f} |"
            )
    text = "\n".join(lines) + "\n"
    (HERE / "ab.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
