import sys

sys.path.insert(0, "/work/main/docs/results/2026-12-25_generalisation")
from pathlib import Path

import numpy as np
from curve import read

from ptdrl.evaluation.stats import mean_ci
from ptdrl.evaluation.sweep import _welch_half as welch

G = Path("/work/runs/gen/multirun")
G8 = Path("/work/runs/gen800/multirun")
t300, b = read([G / str(j) / "evaluate" for j in (1, 3, 5)])
t800, b2 = read([G8 / str(j) / "evaluate" for j in (0, 1, 2)])
routes = sorted(b["Default"])


def mat(t):
    return np.stack([[t[k][r][0] for r in routes] for k in sorted(t) if k[0] == 16])


x3, x8 = mat(t300), mat(t800)
best = np.array([b["Best fixed (1)"][r][0] for r in routes])
dflt = np.array([b["Default"][r][0] for r in routes])
for name, x in (("300k", x3), ("800k", x8)):
    m, ci = mean_ci(x.mean(1))
    print(name, f"{m:.0f} ± {ci:.0f}", [f"{v:.0f}" for v in x.mean(1)])
    for ref, v in (("best", best), ("default", dflt)):
        d = x - v
        mm, sc = mean_ci(d.mean(1))
        _, rc = mean_ci(d.mean(0))
        print(f"  - {ref}: {mm:+.0f} ± {sc:.0f} (route ± {rc:.0f})")
    t = [
        np.mean([r[2] for r in tt.values() if r[1]])
        for k, tt in sorted((t300 if name == "300k" else t800).items())
        if k[0] == 16
    ]
    s = [
        np.mean([r[1] for r in tt.values()])
        for k, tt in sorted((t300 if name == "300k" else t800).items())
        if k[0] == 16
    ]
    print("  time", [f"{v:.1f}" for v in t], "success", s)
_, rc = mean_ci(x8.mean(0) - x3.mean(0))
print(
    "800k - 300k",
    f"{x8.mean() - x3.mean():+.0f} ± {welch(x8.mean(1), x3.mean(1)):.0f} (Welch), route ± {rc:.0f}",
)
assert b == b2, "baselines differ between the 300k and 800k evaluations"
print("baselines equal route by route")
