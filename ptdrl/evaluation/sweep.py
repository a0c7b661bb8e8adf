"""One summary of a Hydra multirun of the pipeline: training seeds as an axis.

A multirun folder holds one job per override combination (``<sweep>/<n>/`` with
``.hydra/overrides.yaml``, ``.hydra/config.yaml`` and ``pipeline.json``, whose evaluate stage
wrote ``records.csv``). Jobs that differ only in a *seed key* (``ddqn.seed`` by default: the
world model, which does not depend on it, is shared by them) are the training seeds of one
*configuration*. Per configuration and method:

* the mean over seeds of each seed's mean total reward (for the job's own ``reward.w``), time of
  successes, success and collision rates, with the 95 % t interval **across seeds**;
* against a reference method: the difference, with the CI across seeds (of the seeds' mean
  differences) beside the **paired per-route** CI (every seed's runs share the evaluation's
  routes: per route the difference averaged over seeds, then a t interval over routes);
* one method across configurations (an ablation against its control): the difference with a
  Welch CI across the two sets of seeds (independent trainings), or, where both configurations
  evaluated the *same* trainings (every stage but the evaluation is the same folder for each
  seed, e.g. ``evaluate.ddqn_weights=best_curve`` against the last weights), a t interval of the
  per-seed differences; beside it the paired per-route CI.

Methods that are not trained (Default, APPLD, the tuned baselines) give the same records in every
seed's job; their CI across seeds is then 0 or undefined, as it should be. A route is an episode
of one map (an evaluation over several maps, e.g. BARN's validation worlds, names the map of each
record); where the records hold a BARN score (``barn_score``), it is summarised and compared like
the total reward.

The learning curves too: each job's DDQN stage evaluated the greedy tuner on fixed held-out
routes every ``ddqn.curve.every`` frames (``greedy.csv``, beside the baselines on the same routes
in ``greedy_lines.json``); :func:`greedy_curve_table` gives, per configuration and evaluation
point, each seed's reward and their mean with the CI across seeds, and
:func:`plot_greedy_curves` draws them.
"""

from __future__ import annotations

import csv
import fnmatch
import json
import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy import stats

from ptdrl.evaluation.stats import fmt, mean_ci

RECORDS = "records.csv"
BARN = "barn_score"  # the records' BARN metric column (evaluations of fixed-route BARN worlds)
GREEDY, GREEDY_LINES = "greedy.csv", "greedy_lines.json"  # the ddqn stage's learning curve


@dataclass(frozen=True)
class Job:
    """One multirun job: its folder, overrides (``key -> value`` text), reward ``w`` and the
    evaluation records (numbers as floats)."""

    folder: Path
    overrides: dict[str, str]
    w: float
    records: list[dict]
    stages: dict[str, Path] = field(default_factory=dict)  # every stage's folder (pipeline.json)

    @property
    def ddqn(self) -> Path | None:
        """The job's ddqn stage folder (its learning curve), if it has one."""
        return self.stages.get("ddqn")


def read_records(path: Path) -> list[dict]:
    """An evaluation ``records.csv``: numeric cells as floats, the rest as text."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such records file")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    need = {"method", "episode", "outcome", "time_s"}
    if not rows or not need <= set(rows[0]):
        raise ValueError(f"{path}: not an evaluation records.csv (needs columns {sorted(need)})")
    for row in rows:
        for key, value in row.items():
            if key != "method":
                try:
                    row[key] = float(value)
                except (TypeError, ValueError):
                    pass
    return rows


# Overrides that change where a job writes or how it reports, not what it computes: they do not
# make a configuration of their own (nor do the hydra.* ones, e.g. the launcher's).
UNRESULTED = ("progress", "stages_dir")


def load_sweeps(folders: Sequence[str | Path], skipped: list[Path] | None = None) -> list[Job]:
    """The jobs of several multirun folders (studies run one after the other, e.g. ablations
    against a control), in the folders' order: :func:`load_sweep` of each."""
    if not folders:
        raise ValueError("no sweep folder given")
    return [job for folder in folders for job in load_sweep(folder, skipped)]


def load_sweep(folder: str | Path, skipped: list[Path] | None = None) -> list[Job]:
    """Every finished job of the multirun ``folder``. A job without an evaluation is an error
    naming it (a summary that silently drops a seed would mislead), unless the caller gives a
    ``skipped`` list: the job is then left out and appended to it."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"sweep folder {folder} does not exist")
    jobs, left_out = [], []
    rerun = (
        "rerun the sweep's command (finished stages are reused), or pass skip_unfinished=true "
        "to summarise the finished jobs alone"
    )
    for job in sorted(p for p in folder.iterdir() if (p / ".hydra" / "overrides.yaml").is_file()):
        overrides = {}
        for item in yaml.safe_load((job / ".hydra" / "overrides.yaml").read_text()) or []:
            key, _, value = str(item).partition("=")
            key = key.lstrip("+~")
            if key not in UNRESULTED and not key.startswith("hydra."):
                overrides[key] = value
        config = yaml.safe_load((job / ".hydra" / "config.yaml").read_text())
        pipeline = job / "pipeline.json"
        stages = json.loads(pipeline.read_text()) if pipeline.is_file() else {}
        evaluate = stages.get("evaluate")
        if not evaluate:
            if skipped is not None:
                left_out.append(job)
                continue
            why = "its pipeline.json has no evaluate stage" if stages else "no pipeline.json"
            raise ValueError(f"job {job}: {why} (unfinished, or not a pipeline): {rerun}")
        records = read_records(Path(evaluate["folder"]) / RECORDS)
        folders = {
            name: Path(stage["folder"])
            for name, stage in stages.items()
            if isinstance(stage, dict) and stage.get("folder")
        }
        jobs.append(Job(job, overrides, float(config["reward"]["w"]), records, folders))
    if not jobs:
        what = (
            "no finished jobs" if left_out else "no multirun jobs (no <job>/.hydra/overrides.yaml)"
        )
        raise ValueError(f"{folder}: {what}")
    if skipped is not None:
        skipped += left_out
    return jobs


def route_key(record: dict) -> tuple[str, float]:
    """The route a record drove: its map (``""`` where the records name none) and episode."""
    return (str(record.get("map", "")), record["episode"])


def job_method(job: Job, pattern: str) -> str:
    """The one method of ``job``'s records that ``pattern`` names: the name itself or a shell
    pattern (e.g. ``PTDRL-*``, the trained tuner whatever its number of sets)."""
    methods = list(dict.fromkeys(r["method"] for r in job.records))
    if pattern in methods:
        return pattern
    hits = [m for m in methods if fnmatch.fnmatchcase(m, pattern)]
    if not hits:
        raise ValueError(f"job {job.folder}: no records of method {pattern!r}")
    if len(hits) > 1:
        raise ValueError(f"job {job.folder}: {pattern!r} names {len(hits)} methods: {hits}")
    return hits[0]


def has_barn_score(jobs: Sequence[Job]) -> bool:
    """Whether every record of ``jobs`` holds a BARN score."""
    return all(isinstance(r.get(BARN), float) for job in jobs for r in job.records)


@dataclass(frozen=True)
class MethodSummary:
    """One configuration's method over its seeds: per-seed means and the seeds' aggregate."""

    config: str
    method: str
    seeds: int
    reward: tuple[float, float]  # mean over seeds, CI half-width across seeds
    time: tuple[float, float]
    success: tuple[float, float]
    collision: tuple[float, float]
    min_dist: tuple[float, float]
    barn: tuple[float, float] = (math.nan, math.nan)  # BARN score (nan: the records have none)


def group_by_config(jobs: Sequence[Job], seed_keys: Sequence[str]) -> dict[str, list[Job]]:
    """Jobs keyed by their overrides without the seed keys (``"key=value, ..."``; "(base)")."""
    groups: dict[str, list[Job]] = {}
    for job in jobs:
        rest = {k: v for k, v in job.overrides.items() if k not in seed_keys}
        name = ", ".join(f"{k}={v}" for k, v in sorted(rest.items())) or "(base)"
        groups.setdefault(name, []).append(job)
    return groups


def summarize_method(config: str, jobs: Sequence[Job], method: str) -> MethodSummary:
    """``method`` over the seeds ``jobs`` of one configuration (see the module)."""
    per_seed, barn = [], has_barn_score(jobs)
    for job in jobs:
        rs = [r for r in job.records if r["method"] == job_method(job, method)]
        times = [r["time_s"] for r in rs if r["outcome"] == "success"]
        gaps = [r["min_human_dist"] for r in rs if math.isfinite(r.get("min_human_dist", math.inf))]
        per_seed.append(
            (
                float(np.mean([r[f"reward_w{job.w:g}"] for r in rs])),
                float(np.mean(times)) if times else math.nan,
                sum(r["outcome"] == "success" for r in rs) / len(rs),
                sum(r["outcome"] == "collision" for r in rs) / len(rs),
                float(np.mean(gaps)) if gaps else math.nan,
                float(np.mean([r[BARN] for r in rs])) if barn else math.nan,
            )
        )
    cols = list(zip(*per_seed, strict=True))
    agg = [mean_ci([x for x in col if not math.isnan(x)]) for col in cols]
    return MethodSummary(config, method, len(jobs), *agg)


def paired_over_seeds(
    jobs: Sequence[Job], method: str, reference: str, column: str | None = None
) -> dict[str, float]:
    """``method − reference`` total reward (or ``column``, e.g. the BARN score): the mean, the
    CI across seeds (t over the seeds' mean differences) and the paired per-route CI (t over
    routes of the difference averaged over seeds). Every job must hold both methods on the same
    routes."""
    episodes, a = _route_rewards(jobs, method, column=column)
    ref_episodes, b = _route_rewards(jobs, reference, column=column)
    if ref_episodes != episodes:
        raise ValueError(f"{method} and {reference} are not paired: they ran other episodes")
    x = a - b  # [S, R]
    mean, seed_ci = mean_ci(x.mean(1))
    _, route_ci = mean_ci(x.mean(0))
    return {"mean": mean, "seed_ci": seed_ci, "route_ci": route_ci, "seeds": len(jobs)}


def summary_table(
    jobs: Sequence[Job], seed_keys: Sequence[str], reference: str | None = None
) -> tuple[str, list[MethodSummary]]:
    """Markdown: one table per configuration (methods in the jobs' order), and, with a
    ``reference`` method, the difference of every other method from it."""
    sections, rows = [], []
    for config, group in group_by_config(jobs, seed_keys).items():
        methods = list(dict.fromkeys(r["method"] for r in group[0].records))
        w, barn = {job.w for job in group}, has_barn_score(group)
        head = [
            "method",
            "seeds",
            f"total reward (w={'/'.join(f'{x:g}' for x in sorted(w))})",
            "time of successes (s)",
            "success",
            "collision",
            "min human dist (m)",
            *(["BARN score"] if barn else []),
        ]
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        for m in methods:
            s = summarize_method(config, group, m)
            rows.append(s)
            cells = [
                fmt(*s.reward),
                fmt(*s.time),
                fmt(*s.success, digits=3),
                fmt(*s.collision, digits=3),
                fmt(*s.min_dist, digits=2),
                *([fmt(*s.barn, digits=3)] if barn else []),
            ]
            lines.append(f"| {m} | {s.seeds} | " + " | ".join(cells) + " |")
        seeds = ", ".join(
            "/".join(job.overrides.get(k, "default") for k in seed_keys) for job in group
        )
        text = f"### {config}\n\n{len(group)} seeds ({', '.join(seed_keys)}: {seeds}); mean over"
        text += " seeds ± 95 % CI across seeds\n\n" + "\n".join(lines)
        if reference and reference in methods:
            head = "| comparison | seeds | Δ total reward | CI across seeds | paired per-route CI |"
            if barn:
                head += " Δ BARN score | CI across seeds | paired per-route CI |"
            diff_lines = [head, "|" + "---|" * (8 if barn else 5)]
            for m in methods:
                if m == reference:
                    continue
                d = paired_over_seeds(group, m, reference)
                line = (
                    f"| {m} − {reference} | {d['seeds']} | {d['mean']:+.1f} | "
                    f"± {_num(d['seed_ci'])} | ± {_num(d['route_ci'])} |"
                )
                if barn:
                    b = paired_over_seeds(group, m, reference, column=BARN)
                    line += (
                        f" {b['mean']:+.3f} | ± {_num(b['seed_ci'], 3)} |"
                        f" ± {_num(b['route_ci'], 3)} |"
                    )
                diff_lines.append(line)
            text += "\n\n" + "\n".join(diff_lines)
        sections.append(text)
    return "\n\n".join(sections) + "\n", rows


def _welch_half(a: np.ndarray, b: np.ndarray, level: float = 0.95) -> float:
    """Half-width of the CI of ``mean(b) - mean(a)`` for two independent samples of unequal
    variance (Welch–Satterthwaite degrees of freedom); nan with fewer than 2 values in either."""
    if a.size < 2 or b.size < 2:
        return math.nan
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    if va + vb == 0:
        return 0.0
    dof = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    return float(stats.t.ppf(0.5 + level / 2, dof) * math.sqrt(va + vb))


def _route_rewards(
    jobs: Sequence[Job], method: str, w: float | None = None, column: str | None = None
) -> tuple[list[tuple[str, float]], np.ndarray]:
    """The routes (:func:`route_key`, sorted) and ``[seeds, routes]``: ``method``'s (see
    :func:`job_method`) total reward per route in each seed's job, at that job's own ``w`` (or
    at ``w``, a column the records must have), or its ``column`` (e.g. the BARN score)."""
    rows, episodes = [], None
    for job in jobs:
        key = column or f"reward_w{job.w if w is None else w:g}"
        name = job_method(job, method)
        rs = {route_key(r): r.get(key) for r in job.records if r["method"] == name}
        if any(v is None for v in rs.values()):
            raise ValueError(f"job {job.folder}: its records have no {key} column")
        if episodes is None:
            episodes = sorted(rs)
        elif sorted(rs) != episodes:
            raise ValueError(f"job {job.folder}: {method} ran other routes than its other seeds")
        rows.append([rs[e] for e in episodes])
    return episodes, np.asarray(rows)


def _same_routes(a: Sequence[Job], b: Sequence[Job], method: str) -> str | None:
    """Why two configurations' evaluations are *not* paired route by route (None: they are).
    Paired means: the same episodes, and an untrained method other than ``method`` (the first of
    ``a``'s records, e.g. Default) that ended every route with the same outcome and time in both,
    i.e. the same routes and crowds."""
    ra, rb = a[0].records, b[0].records
    trained = {job_method(a[0], method), job_method(b[0], method)}
    anchors = [m for m in dict.fromkeys(r["method"] for r in ra) if m not in trained]
    if not anchors:
        return f"no method beside {method} to check that the routes are the same"
    anchor = anchors[0]

    def key(records: list[dict]) -> dict:
        return {route_key(r): (r["outcome"], r["time_s"]) for r in records if r["method"] == anchor}

    ka, kb = key(ra), key(rb)
    if not kb:
        return f"{anchor} is not in both"
    if set(ka) != set(kb):
        return "other episodes"
    for e in sorted(ka):
        if ka[e] != kb[e]:
            return f"{anchor} differs on episode {e[1]:g}" + (f" of {e[0]}" if e[0] else "")
    return None


def _seed_of(job: Job, seed_keys: Sequence[str]) -> tuple[str, ...]:
    """The job's seed: its values of the seed keys ("" where it does not override one)."""
    return tuple(job.overrides.get(k, "") for k in seed_keys)


def same_trainings(a: Sequence[Job], b: Sequence[Job], seed_keys: Sequence[str]) -> bool:
    """Whether two configurations' jobs evaluated the same trainings: the same seeds, and for
    each seed every stage but ``evaluate`` in the same folder (so they differ only in how the
    trained tuners were evaluated, e.g. ``evaluate.ddqn_weights`` or a fallback margin). Their
    seeds are then paired, not independent."""

    def trained(jobs: Sequence[Job]) -> dict[tuple[str, ...], dict[str, Path]]:
        return {
            _seed_of(j, seed_keys): {k: v for k, v in j.stages.items() if k != "evaluate"}
            for j in jobs
        }

    ta, tb = trained(a), trained(b)
    if len(ta) != len(a) or len(tb) != len(b):
        return False  # two jobs of one configuration with the same seed: not a seed axis
    return set(ta) == set(tb) and all(ta[s] and ta[s] == tb[s] for s in ta)


def _find_config(groups: dict[str, list[Job]], name: str | None) -> str:
    """The configuration ``name`` names: its full name, or the one configuration that has every
    ``key=value`` of ``name`` (``"ddqn.gamma=0.99, ddqn.n_step=5"``); None: the first."""
    if name is None:
        return next(iter(groups))
    if name in groups:
        return name
    want = {part.strip() for part in str(name).split(",") if part.strip()}
    hits = [c for c in groups if want <= set(c.split(", "))]
    if len(hits) != 1:
        why = "matches no configuration" if not hits else f"matches {len(hits)} configurations"
        raise ValueError(f"reference configuration {name!r} {why}; the sweep has: {list(groups)}")
    return hits[0]


def compare_configs(
    jobs: Sequence[Job],
    seed_keys: Sequence[str],
    method: str,
    reference: str | None = None,
    w: float | None = None,
) -> list[dict]:
    """``method`` (a name or pattern, :func:`job_method`) in every configuration against
    ``method`` in the ``reference`` configuration (see :func:`_find_config`; None: the first):
    the ablation table, scored at each job's own ``reward.w`` or, given ``w``, all at that one
    (e.g. a w = 2 policy against a w = 1 one). Per configuration the mean over seeds, and the
    difference with the CI **across seeds** and the **paired per-route** CI (per route each
    configuration's mean over its seeds, then a t interval of the difference over routes) where
    the evaluations ran the same routes (see :func:`_same_routes`; else ``route_ci`` is nan and
    ``unpaired`` says why). Across seeds: a Welch interval of the difference of the seed means
    where the two configurations' seeds are independent trainings, or a t interval of the
    per-seed differences where they evaluated the same trainings (:func:`same_trainings`;
    ``same_trainings`` in the row says which)."""
    groups = {
        config: sorted(group, key=lambda j: _seed_of(j, seed_keys))  # seed-aligned rows
        for config, group in group_by_config(jobs, seed_keys).items()
    }
    reference = _find_config(groups, reference)
    ref_eps, ref = _route_rewards(groups[reference], method, w)
    rows = []
    for config, group in groups.items():
        eps, x = _route_rewards(group, method, w)
        mean, seed_half = mean_ci(x.mean(1))
        row = {"config": config, "seeds": len(group), "mean": mean, "seed_half": seed_half}
        if config != reference:
            same = eps == ref_eps
            why = _same_routes(groups[reference], group, method) if same else "other episodes"
            trained = same_trainings(groups[reference], group, seed_keys)
            row.update(
                difference_over_seeds(ref, x, paired=why is None, same_trainings=trained),
                unpaired=why,
                same_trainings=trained,
            )
        rows.append(row)
    return rows


def difference_over_seeds(
    ref: np.ndarray, x: np.ndarray, paired: bool = True, same_trainings: bool = False
) -> dict[str, float]:
    """``x − ref`` for two sets of trainings, ``[seeds, routes]`` rewards each: the difference of
    the seed means (``delta``), its CI across seeds (``seed_ci``: Welch for independent
    trainings; with ``same_trainings``, row ``i`` of both is one training evaluated two ways,
    and the CI is a t interval of the per-seed differences) and, where both ran the same routes
    (``paired``), the per-route CI (``route_ci``: per route each set's mean over its seeds,
    then a t interval of the difference over routes; else nan)."""
    route_ci = mean_ci(x.mean(0) - ref.mean(0))[1] if paired else math.nan
    if same_trainings:
        if x.shape[0] != ref.shape[0]:
            raise ValueError(f"same trainings, but {x.shape[0]} and {ref.shape[0]} seeds")
        seed_ci = mean_ci(x.mean(1) - ref.mean(1))[1]
    else:
        seed_ci = _welch_half(ref.mean(1), x.mean(1))
    return {
        "delta": float(x.mean(1).mean() - ref.mean(1).mean()),
        "seed_ci": seed_ci,
        "route_ci": route_ci,
    }


def _shared(rows: Sequence[dict]) -> set[str]:
    """The ``key=value`` overrides that every row's configuration has."""
    return set.intersection(*(set(r["config"].split(", ")) for r in rows))


def comparison_table(rows: Sequence[dict], method: str) -> str:
    """Markdown of :func:`compare_configs` (the first row without ``delta`` is the reference)."""
    ref = next(r for r in rows if "delta" not in r)
    names = short_labels([r["config"] for r in rows])
    lines = [
        f"### {method} across configurations (reference: {names[ref['config']]})",
        "",
        "Mean over seeds ± 95 % CI across seeds; Δ = configuration − reference, with a Welch CI"
        " across the two sets of seeds (a t interval of the per-seed differences where both"
        " evaluated the same trainings) and the paired per-route CI. Configurations without the"
        f" overrides they all share: {', '.join(sorted(_shared(rows))) or 'none'}.",
        "",
        "| configuration | seeds | total reward | Δ | CI across seeds | paired per-route CI |",
        "|---|---|---|---|---|---|",
    ]
    notes = []
    for r in rows:
        cells = [names[r["config"]], str(r["seeds"]), fmt(r["mean"], r["seed_half"])]
        if "delta" in r:
            cells += [f"{r['delta']:+.1f}", f"± {_num(r['seed_ci'])}", f"± {_num(r['route_ci'])}"]
            if r["unpaired"]:
                notes.append(
                    f"{names[r['config']]}: not paired with the reference ({r['unpaired']})"
                )
            if r.get("same_trainings"):
                notes.append(
                    f"{names[r['config']]}: the reference's trainings, evaluated otherwise"
                    " (CI across seeds paired by seed)"
                )
        else:
            cells += ["(reference)", "", ""]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines + ([""] + [f"- {n}" for n in notes] if notes else [])) + "\n"


def _num(x: float, digits: int = 1) -> str:
    return "—" if math.isnan(x) else f"{x:.{digits}f}"


def short_labels(configs: Sequence[str]) -> dict[str, str]:
    """Each configuration's name (``k=v, k=v, ...``) without the overrides every configuration
    shares: what tells them apart, for figure titles and labels (a lone configuration keeps its
    name; one that has only the shared overrides, a control, is "(shared overrides only)")."""
    parts = {c: c.split(", ") for c in configs}
    if len(parts) < 2:
        return {c: c for c in configs}
    common = set.intersection(*(set(p) for p in parts.values()))
    return {
        c: ", ".join(x for x in p if x not in common) or "(shared overrides only)"
        for c, p in parts.items()
    }


def plot_time_vs_distance(rows: Sequence[MethodSummary], path: Path) -> None:
    """Time of successes against the smallest gap to people: one point per method and
    configuration (the seeds' mean, with their CIs as error bars)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    configs = list(dict.fromkeys(r.config for r in rows))
    names = short_labels(configs)
    markers = "osD^v<>ph*"
    for row in rows:
        if math.isnan(row.time[0]) or math.isnan(row.min_dist[0]):
            continue
        marker = markers[configs.index(row.config) % len(markers)]
        ax.errorbar(
            row.min_dist[0],
            row.time[0],
            xerr=np.nan_to_num(row.min_dist[1]),
            yerr=np.nan_to_num(row.time[1]),
            fmt=marker,
            capsize=3,
        )
        label = row.method if len(configs) == 1 else f"{row.method} [{names[row.config]}]"
        ax.annotate(
            label,
            (row.min_dist[0], row.time[0]),
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=7,
        )
    ax.set_xlabel("smallest gap to a person per episode (m, mean over seeds)")
    ax.set_ylabel("time of successful episodes (s, mean over seeds)")
    ax.set_title("sweep summary: time against room, 95% CI across seeds", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def read_greedy_curve(folder: Path) -> tuple[dict[int, float], dict[str, float]]:
    """A ddqn stage folder's learning curve: ``{frames: mean total reward}`` of the greedy tuner
    and ``{baseline: mean total reward}`` on the same routes (empty where the stage had none)."""
    curve, lines = {}, {}
    if (folder / GREEDY).is_file():
        with (folder / GREEDY).open(newline="") as f:
            curve = {int(float(r["frames"])): float(r["reward"]) for r in csv.DictReader(f)}
    if (folder / GREEDY_LINES).is_file():
        lines = {
            k: float(v["reward"])
            for k, v in json.loads((folder / GREEDY_LINES).read_text()).items()
        }
    return curve, lines


def greedy_curve_table(jobs: Sequence[Job], seed_keys: Sequence[str]) -> tuple[str, dict]:
    """Markdown: per configuration, the greedy tuner's mean total reward at every evaluation
    point that all its seeds reached — each seed's, and their mean ± 95 % CI across seeds — and
    the baselines' lines; and the curves themselves ``{config: {"frames", "seeds" [S, T],
    "lines"}}`` for :func:`plot_greedy_curves`. Empty where no job has a learning curve."""
    sections, data = [], {}
    for config, group in group_by_config(jobs, seed_keys).items():
        curves = [read_greedy_curve(job.ddqn) for job in group if job.ddqn is not None]
        curves = [c for c in curves if c[0]]
        if not curves:
            continue
        frames = sorted(set.intersection(*(set(c) for c, _ in curves)))
        seeds = np.asarray([[c[f] for f in frames] for c, _ in curves])  # [S, T]
        lines = curves[0][1]
        data[config] = {"frames": frames, "seeds": seeds, "lines": lines}
        head = ["frames", *(f"seed {i}" for i in range(len(curves))), "mean ± CI across seeds"]
        rows = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        for t, f in enumerate(frames):
            cells = [f"{x:.1f}" for x in seeds[:, t]]
            rows.append(f"| {f} | " + " | ".join(cells) + f" | {fmt(*mean_ci(seeds[:, t]))} |")
        base = "; ".join(f"{name} {value:.1f}" for name, value in lines.items())
        text = f"### {config}: the greedy tuner on the learning curve's routes\n\n"
        text += "\n".join(rows) + (f"\n\nOn the same routes: {base}." if base else "")
        sections.append(text)
    return ("\n\n".join(sections) + "\n") if sections else "", data


def plot_greedy_curves(data: dict, path: Path) -> None:
    """One panel per configuration: each seed's greedy curve (thin), their mean with the 95 %
    CI across seeds (band), and the baselines' lines on the same routes (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(data)
    names = short_labels(list(data))
    fig, axes = plt.subplots(1, n, figsize=(6.5 * n, 4.5), squeeze=False)
    for ax, (config, d) in zip(axes[0], data.items(), strict=True):
        frames, seeds = np.asarray(d["frames"]), d["seeds"]
        for i, row in enumerate(seeds):
            ax.plot(
                frames, row, color="tab:blue", lw=0.8, alpha=0.45, label="seeds" if i == 0 else None
            )
        stats = [mean_ci(seeds[:, t]) for t in range(len(frames))]
        mean = np.asarray([m for m, _ in stats])
        half = np.nan_to_num(np.asarray([h for _, h in stats]))
        ax.plot(frames, mean, "o-", color="tab:blue", lw=2, label=f"mean of {len(seeds)} seeds")
        ax.fill_between(frames, mean - half, mean + half, color="tab:blue", alpha=0.15, lw=0)
        for i, (name, value) in enumerate(d["lines"].items()):
            ax.axhline(value, color=f"C{i + 1}", ls="--", lw=1, label=name)
        ax.set_title(textwrap.fill(names[config], 70), fontsize=9)
        ax.set_xlabel("frames")
        ax.set_ylabel("total reward, mean over the curve's routes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("learning curves across training seeds (95% CI band)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
