"""One summary of a pipeline multirun: per configuration and method, the mean over training
seeds with 95 % CIs across seeds (and, against ``reference``, the paired per-route CI beside).

python experiments/sweep_summary.py sweep=multirun/pipeline/<date> [reference=PTDRL-8]
    [seed_keys=[ddqn.seed]] [output=<folder>]

Writes ``summary.md`` and ``time_vs_distance.png`` (time of successes against the smallest gap to
people, one point per method and configuration) into ``output`` (default ``<sweep>/summary``),
and, where the jobs' DDQN stages drew learning curves, their table in ``summary.md`` and
``greedy_curves.png`` (every seed's curve, their mean and CI, the baselines' lines).
See :mod:`ptdrl.evaluation.sweep`.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig
from stage_main import resolved

from ptdrl.evaluation.sweep import (
    greedy_curve_table,
    load_sweep,
    plot_greedy_curves,
    plot_time_vs_distance,
    summary_table,
)


@hydra.main(version_base=None, config_path="../conf", config_name="sweep_summary")
def main(cfg: DictConfig) -> None:
    c = resolved(cfg)
    sweep = Path(to_absolute_path(str(c["sweep"])))
    out = Path(to_absolute_path(str(c["output"]))) if c["output"] else sweep / "summary"
    jobs = load_sweep(sweep)
    seed_keys = [str(k) for k in c["seed_keys"]]
    text, rows = summary_table(jobs, seed_keys, c["reference"])
    curves, curve_data = greedy_curve_table(jobs, seed_keys)
    text += f"\n{curves}" if curves else ""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.md").write_text(f"# Sweep {sweep}\n\n{len(jobs)} jobs\n\n{text}")
    plot_time_vs_distance(rows, out / "time_vs_distance.png")
    if curve_data:
        plot_greedy_curves(curve_data, out / "greedy_curves.png")
    print(text)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
