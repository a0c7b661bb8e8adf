"""One summary of a pipeline multirun: per configuration and method, the mean over training
seeds with 95 % CIs across seeds (and, against ``reference``, the paired per-route CI beside).

python experiments/sweep_summary.py sweep=multirun/pipeline/<date> [reference=PTDRL-8]
    [seed_keys=[ddqn.seed]] [output=<folder>]
python experiments/sweep_summary.py 'sweep=[<control multirun>,<ablation multirun>]' \
    compare.method=PTDRL-8 ["compare.reference='<key=value ...>'"]   # (quoted: it holds an =)

Writes ``summary.md`` and ``time_vs_distance.png`` (time of successes against the smallest gap to
people, one point per method and configuration) into ``output`` (default ``<sweep>/summary``),
and, where the jobs' DDQN stages drew learning curves, their table in ``summary.md`` and
``greedy_curves.png`` (every seed's curve, their mean and CI, the baselines' lines). Several
multirun folders are read as one sweep; with ``compare.method``, one method across the
configurations (an ablation against its control; CIs across seeds and per route).
See :mod:`ptdrl.evaluation.sweep`.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig
from stage_main import resolved

from ptdrl.evaluation.sweep import (
    compare_configs,
    comparison_table,
    greedy_curve_table,
    load_sweeps,
    plot_greedy_curves,
    plot_time_vs_distance,
    summary_table,
)
from ptdrl.io import atomic_write_text


@hydra.main(version_base=None, config_path="../conf", config_name="sweep_summary")
def main(cfg: DictConfig) -> None:
    c = resolved(cfg)
    given = c["sweep"] if isinstance(c["sweep"], list) else [c["sweep"]]
    sweeps = [Path(to_absolute_path(str(s))) for s in given]
    out = Path(to_absolute_path(str(c["output"]))) if c["output"] else sweeps[0] / "summary"
    skipped: list[Path] = []
    jobs = load_sweeps(sweeps, skipped if c["skip_unfinished"] else None)
    for job in skipped:
        print(f"left out, unfinished: {job}")
    seed_keys = [str(k) for k in c["seed_keys"]]
    text, rows = summary_table(jobs, seed_keys, c["reference"])
    if c["compare"]["method"]:
        method = str(c["compare"]["method"])
        w = c["compare"]["w"]
        versus = compare_configs(
            jobs, seed_keys, method, c["compare"]["reference"], None if w is None else float(w)
        )
        text += "\n" + comparison_table(versus, method)
    curves, curve_data = greedy_curve_table(jobs, seed_keys)
    text += f"\n{curves}" if curves else ""
    out.mkdir(parents=True, exist_ok=True)
    names = ", ".join(str(s) for s in sweeps)
    left_out = "".join(f"- left out, unfinished: `{job}`\n" for job in skipped)
    atomic_write_text(
        out / "summary.md", f"# Sweep {names}\n\n{len(jobs)} jobs\n{left_out}\n{text}"
    )
    plot_time_vs_distance(rows, out / "time_vs_distance.png")
    if curve_data:
        plot_greedy_curves(curve_data, out / "greedy_curves.png")
    print(text)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
