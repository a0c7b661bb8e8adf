"""Fixed-set baselines: hold each parameter set (default and 0..7) for whole episodes.

python experiments/fixed_sets.py                                   # 20 paired episodes per set
python experiments/fixed_sets.py episodes=3 max_steps=150 num_humans=5   # smoke run
python experiments/fixed_sets.py safety=enabled                    # with the safety layer
python experiments/fixed_sets.py records=outputs/fixed_sets/<run>/fixed_sets/episodes.csv
                                                                   # tables and figures again

Options (``conf/fixed_sets.yaml``): ``episodes`` (batch size of each set's NavEnv), ``seed``,
``max_steps``, ``num_humans``, ``w_values`` (proximity weights of the recomputed paper reward),
``output`` (folder under the Hydra run dir). One NavEnv per set, all with the same seed and batch
size, so env ``i`` of every set starts from the same route and crowd (paired episodes; checked at
reset). Only each env's first episode counts. Per episode: outcome, time, the paper's cumulative
reward ``sum_t |v_t| (-w if min_dist_t < d else 1) - v_max`` for every ``w``, the smallest
body-to-body gap to a human, the fraction of steps with ``min_dist < d``, the mean speed and who
moved at a contact. Writes ``episodes.csv``, ``table.md`` (outcomes with the collision kinds;
then speed against room: gaps and collision rates with 95% CIs), ``time_vs_reward.png`` and
``speed_vs_gap.png``, and prints the tables (with, per ground-truth context, each set's reward
per step: what the reward makes optimal there). ``records=<episodes.csv>`` makes the tables and
figures of an earlier run's episodes again, without rolling out.

Every failed episode is also put into a failure class (``ptdrl/evaluation/failures.py``: blocked
by a person, stuck with nobody near, oscillation, too slow, unreachable, or the collision's kind;
thresholds in ``failures``): ``failures.csv`` (one row per failed episode, with the figures
behind its class), a failure table in ``table.md`` and ``failures_<set>.png`` (the map with each
episode's path, failures coloured by class, for the sets in ``failure_maps``).
"""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path

import hydra
import matplotlib
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import get_original_cwd
from omegaconf import DictConfig, OmegaConf
from stage_main import absolute_paths

from ptdrl.config import bind
from ptdrl.envs.factory import make_nav_env
from ptdrl.evaluation.failures import (
    FailureRules,
    TraceRecorder,
    classify_failures,
    failure_table,
)
from ptdrl.evaluation.plots import plot_failures
from ptdrl.evaluation.rollout import rollout_episodes
from ptdrl.evaluation.stats import mean_ci
from ptdrl.evaluation.tables import context_reward_table, outcome_table, speed_safety_table
from ptdrl.policies.fixed import FixedSetPolicy

matplotlib.use("Agg")
import matplotlib.pyplot as plt


@hydra.main(version_base=None, config_path="../conf", config_name="fixed_sets")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = absolute_paths(OmegaConf.to_container(cfg, resolve=True))
    episodes, seed = int(c["episodes"]), int(c["seed"])
    w_values = [float(w) for w in c["w_values"]]
    if episodes < 1 or not w_values:
        raise ValueError("need episodes >= 1 and at least one value in w_values")
    rules = bind(FailureRules, c["failures"], "failures")
    out = Path(c["output"])
    if not out.is_absolute():  # relative to this run's Hydra output folder
        out = Path(HydraConfig.get().runtime.output_dir) / out
    out.mkdir(parents=True, exist_ok=True)
    if c.get("records"):
        records = read_csv(Path(c["records"]))
        names = list(dict.fromkeys(r["method"] for r in records))  # the run's order
        beside = Path(c["records"]).with_name("failures.csv")
        failures = read_csv(beside, FAILURE_COLUMNS) if beside.is_file() else None
        report(records, names, w_values, out, failures)
        return

    base_dir = get_original_cwd()
    first = make_nav_env(c, batch_size=episodes, seed=seed, base_dir=base_dir)
    names = list(first.param_sets.names)
    order = sorted(range(len(names)), key=lambda i: (names[i] != "default", i))  # default first
    shared = {"occ_map": first.world.map, "fields": first.world.fields}
    chosen = c["failure_maps"]
    if chosen is None:
        chosen = ["default" if "default" in names else names[0]]
    names_in_maps = [str(x) for x in chosen]
    unknown = sorted(set(names_in_maps) - set(names))
    if unknown:
        raise ValueError(f"failure_maps: {unknown} are not sets of this run ({names})")
    print(
        f"{len(names)} sets, {episodes} paired episodes each (seed {seed}), "
        f"{c['crowd']['num_humans']} humans, max {c['env']['episode']['max_steps']} steps, "
        f"d = {first.reward_cfg.d} m, v_max = {first.v_max} m/s"
    )
    del first

    records: list[dict] = []
    failures: list[dict] = []
    reference: dict[str, torch.Tensor] | None = None
    for idx in order:
        set_cfg = copy.deepcopy(c)
        # The set in force at reset shapes the first cost-map: make it the held set too.
        set_cfg["env"]["episode"]["initial_set"] = idx
        env = make_nav_env(set_cfg, batch_size=episodes, seed=seed, base_dir=base_dir, **shared)
        recorder = TraceRecorder()
        recs, start = rollout_episodes(
            env, FixedSetPolicy(idx), f"set {names[idx]}", w_values, on_step=recorder
        )
        for rec in recs:
            rec["method"] = names[idx]
        trace = recorder.tensors()
        failed = classify_failures(recs, trace, env.episode_cfg.dt, rules)
        failures += failed
        if names[idx] in names_in_maps:
            title = f"{env.world.map.name}: set {names[idx]}, failures by class"
            plot_failures(
                env.world.map, trace["pos"], recs, failed, title, out / f"failures_{names[idx]}.png"
            )
        if reference is None:
            reference = start
        for key, value in start.items():
            if not torch.equal(value, reference[key]):
                raise AssertionError(f"set {names[idx]}: episodes are not paired ({key} differs)")
        records += recs

    write_csv(records, out / "episodes.csv")
    if failures:
        write_csv(failures, out / "failures.csv")
    report(records, [names[i] for i in order], w_values, out, failures)


# Columns a failures.csv must have (``records=`` re-reads it beside the episodes.csv).
FAILURE_COLUMNS = {"method", "episode", "outcome", "failure"}


def report(
    records: list[dict],
    names: list[str],
    w_values: list[float],
    out: Path,
    failures: list[dict] | None = None,
) -> None:
    """``table.md``, ``time_vs_reward.png`` and ``speed_vs_gap.png`` of the sets ``names``, with
    the failure table when ``failures`` (rows of ``classify_failures``) is given."""
    per_context = [
        "Reward per step in each ground-truth context (bold: the best set there)\n\n"
        + context_reward_table(records, names, w, label="set")
        for w in w_values
        if all(f"reward_w{w:g}_gt" in r for r in records)
    ]
    table = "\n\n".join(
        [
            outcome_table(records, names, w_values, label="set"),
            speed_safety_table(records, names, label="set"),
            *per_context,
        ]
        + (
            []
            if failures is None
            else [
                "Failures by class (share of episodes)\n\n"
                + failure_table(failures, records, names)
            ]
        )
    )
    (out / "table.md").write_text(table + "\n")
    plot(records, names, w_values[0], out / "time_vs_reward.png")
    plot_speed_vs_gap(records, names, out / "speed_vs_gap.png")
    print(table)
    print(f"wrote {out.resolve()}")


def write_csv(records: list[dict], path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)


# Columns an episodes.csv must have.
EPISODE_COLUMNS = {"method", "outcome", "min_human_dist", "mean_speed"}


def read_csv(path: Path, columns: set[str] = EPISODE_COLUMNS) -> list[dict]:
    """The rows of an ``episodes.csv`` (or ``failures.csv``) with at least ``columns``: numbers
    as floats, other cells as text."""
    if not path.is_file():
        raise FileNotFoundError(f"records={path}: no such file")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or not columns <= set(rows[0]):
        raise ValueError(f"{path}: not a {path.name} of experiments/fixed_sets.py")
    for row in rows:
        for key, value in row.items():
            if key == "method":
                continue
            if value.startswith("["):  # per-context lists ([4], [4][N])
                row[key] = json.loads(value)
                continue
            try:
                row[key] = float(value)
            except ValueError:
                pass
    return rows


def plot_speed_vs_gap(records: list[dict], names: list[str], path: Path) -> None:
    """Per set: mean speed vs. the mean smallest gap to a person (95% CIs), labelled with the
    collision rate: slower sets should keep more room."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name in names:
        rs = [r for r in records if r["method"] == name]
        v, v_ci = mean_ci([r["mean_speed"] for r in rs])
        g, g_ci = mean_ci([r["min_human_dist"] for r in rs if np.isfinite(r["min_human_dist"])])
        hits = sum(r["outcome"] == "collision" for r in rs) / len(rs)
        ax.errorbar(v, g, xerr=np.nan_to_num(v_ci), yerr=np.nan_to_num(g_ci), fmt="o", capsize=3)
        ax.annotate(
            f"{name} ({hits:.0%})", (v, g), textcoords="offset points", xytext=(4, 4), fontsize=8
        )
    ax.set_xlabel("mean speed (m/s)")
    ax.set_ylabel("smallest gap to a person per episode (m, mean)")
    ax.set_title("fixed parameter sets: speed against room (collision rate), 95% CI", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(records: list[dict], names: list[str], w: float, path: Path) -> None:
    """Per set: mean time of successful episodes vs. mean cumulative reward, 95% CIs."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    skipped = []
    for name in names:
        rs = [r for r in records if r["method"] == name]
        times = [r["time_s"] for r in rs if r["outcome"] == "success"]
        if not times:
            skipped.append(name)
            continue
        t, t_ci = mean_ci(times)
        g, g_ci = mean_ci([r[f"reward_w{w:g}"] for r in rs])
        ax.errorbar(
            t, g, xerr=np.nan_to_num(t_ci), yerr=np.nan_to_num(g_ci), fmt="o", capsize=3, label=name
        )
        ax.annotate(name, (t, g), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel("mean time of successful episodes (s)")
    ax.set_ylabel(f"mean cumulative reward (w={w:g})")
    title = "fixed parameter sets (95% CI)"
    if skipped:
        title += f"; no success: {', '.join(skipped)}"
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if len(names) > len(skipped):
        ax.legend(title="set", fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
