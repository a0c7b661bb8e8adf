"""The evaluate stage wired up: methods from config -> paired rollouts -> tables, CSV/JSON, plots.

``experiments/evaluate.py`` and the pipeline call :func:`run_evaluate`.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
import yaml
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from ptdrl.config import CONF_DIR
from ptdrl.envs.render import render_env, save_episode
from ptdrl.evaluation.plots import plot_trajectories, plot_value_function
from ptdrl.evaluation.protocol import (
    EvaluationResult,
    MethodSpec,
    build_env_and_policy,
    run_evaluation,
)
from ptdrl.evaluation.rollout import nav_env_of
from ptdrl.evaluation.tables import outcome_table, paired_table, table_ii, usage_table
from ptdrl.params import load_parameter_sets


def build_methods(cfg: Mapping[str, Any]) -> list[MethodSpec]:
    """Baselines of ``cfg['baselines']`` then every ``cfg['ptdrl']`` entry (``params``: the name
    of the ``conf/params`` file it was trained with)."""
    methods: list[MethodSpec] = []
    families = list(cfg["baselines"])
    unknown = sorted(set(families) - {"default", "appld", "appld_oracle", "random", "fixed"})
    if unknown:
        raise ValueError(f"config 'baselines': unknown families {unknown}")
    if "default" in families:
        methods.append(MethodSpec("Default", "fixed", set_name=str(cfg["default_set"])))
    ctx_sets = {k: str(v) for k, v in cfg["appld"]["context_sets"].items()}
    if "appld" in families and cfg.get("classifier"):
        methods.append(MethodSpec("APPLD", "appld", context_sets=ctx_sets))
    if "appld_oracle" in families:
        methods.append(MethodSpec("APPLD-oracle", "appld_oracle", context_sets=ctx_sets))
    for i, entry in enumerate(cfg.get("ptdrl") or []):
        missing = [k for k in ("name", "ddqn", "vae", "mdnrnn") if not entry.get(k)]
        if missing or not (entry.get("params") or entry.get("sets")):
            raise ValueError(f"config 'ptdrl[{i}]': missing {missing or ['params (or sets)']}")
        if entry.get("sets"):
            sets = tuple(str(s) for s in entry["sets"])
        else:
            sets = load_parameter_sets(CONF_DIR / "params" / f"{entry['params']}.yaml").names
        methods.append(
            MethodSpec(
                str(entry["name"]),
                "ptdrl",
                sets=tuple(sets),
                ddqn=str(entry["ddqn"]),
                vae=str(entry["vae"]),
                mdnrnn=str(entry["mdnrnn"]),
            )
        )
    if "random" in families:
        r = cfg["random"]
        methods.append(
            MethodSpec(
                "Random",
                "random",
                sets=tuple(str(s) for s in r["sets"]),
                min_hold=int(r["min_hold"]),
                max_hold=int(r["max_hold"]),
            )
        )
    if "fixed" in families:
        methods += [MethodSpec(f"set {s}", "fixed", set_name=str(s)) for s in cfg["fixed_sets"]]
    return methods


def env_parameter_config(name: str) -> dict:
    """The ``conf/params/<name>.yaml`` entry: the sets of every evaluation env."""
    path = CONF_DIR / "params" / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"config 'env_params': no parameter-set file {path}")
    data = yaml.safe_load(path.read_text())
    return {"file": None, "sets": data["sets"]}


def run_evaluate(cfg: Mapping[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Evaluate every method of ``cfg`` (resolved ``conf/evaluate.yaml``, absolute paths) and
    write the outputs listed there into ``out_dir``; returns the summary (tables as text)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = dict(cfg) | {"params": env_parameter_config(str(cfg["env_params"]))}
    methods = build_methods(cfg)
    classifier = None
    if cfg.get("classifier"):
        from ptdrl.modules.context_classifier import load_context_classifier

        model = load_context_classifier(cfg["classifier"], cfg["env"]["device"])
        classifier = model.predict
    w_values = [float(w) for w in cfg["w_values"]]
    res = run_evaluation(
        cfg,
        methods,
        int(cfg["episodes"]),
        int(cfg["seed"]),
        w_values,
        classifier,
        bool(cfg["progress"]),
    )
    records, traces, env_sets = res.records, res.traces, res.param_sets
    names = [m.name for m in methods]
    ptdrl = [m.name for m in methods if m.kind == "ptdrl"]
    baselines = [n for n in ("Default", "APPLD", "APPLD-oracle", "Random") if n in names]
    attribution = "cls" if classifier is not None else "gt"
    sections = [
        f"# Evaluation: {cfg['episodes']} paired episodes per method (seed {cfg['seed']}, "
        f"map {cfg['map'].get('path') or cfg['map']['kind'] + ' seed ' + str(cfg['map'].get('seed'))}, "
        f"{cfg['crowd']['num_humans']} humans, d = {cfg['reward']['d']} m)",
        "## Outcomes\n\n" + outcome_table(records, names, w_values),
    ]
    summary: dict[str, Any] = {"methods": names, "tables": {}}
    for w in w_values:
        main_cols = [n for n in ("Default", "APPLD", *ptdrl) if n in names]
        extra_cols = [n for n in names if n not in main_cols]
        t_cls = table_ii(records, main_cols + extra_cols, w, attribution)
        t_gt = table_ii(records, main_cols + extra_cols, w, "gt")
        sections.append(
            f"## Table II, w = {w:g} (contexts by {'the APPLD classifier' if attribution == 'cls' else 'ground truth'})\n\n{t_cls}"
        )
        if attribution == "cls":
            sections.append(f"## Table II, w = {w:g} (contexts by ground truth)\n\n{t_gt}")
        summary["tables"][f"w{w:g}"] = t_cls
        if ptdrl and baselines:
            p = paired_table(records, ptdrl, baselines, w)
            sections.append(f"## Paired differences, w = {w:g} (PTDRL − baseline)\n\n{p}")
            summary["tables"][f"paired_w{w:g}"] = p
    usage_methods = [n for n in (*ptdrl, "APPLD", "APPLD-oracle") if n in names]
    if usage_methods:
        sections.append(
            "## Parameter-set usage per ground-truth context\n\n"
            + usage_table(records, usage_methods, env_sets.names)
        )
    text = "\n\n".join(sections) + "\n"
    (out / "results.md").write_text(text)
    (out / "results.json").write_text(json.dumps(records, indent=1))
    _write_records_csv(records, out / "records.csv")

    plot_methods = cfg["plots"].get("methods") or [
        n for n in ("Default", "APPLD", *ptdrl) if n in names
    ]
    for w in w_values:
        plot_value_function(
            traces,
            plot_methods,
            w,
            float(cfg["reward"]["d"]),
            res.v_max,
            out / f"value_function_w{w:g}.png",
        )
    eps = [e for e in cfg["plots"]["trajectory_episodes"] if e < int(cfg["episodes"])]
    if eps:
        plot_trajectories(
            res.occ_map, traces, plot_methods, eps, env_sets.names, out / "trajectories.png"
        )
    gif_method = cfg["plots"].get("gif_method")
    if gif_method is None:
        gif_method = ptdrl[0] if ptdrl else names[0]
    if gif_method:
        spec = next((m for m in methods if m.name == gif_method), None)
        if spec is None:
            raise ValueError(f"config 'plots.gif_method': {gif_method!r} is not one of {names}")
        record_episode_gif(cfg, spec, res, classifier, out / "episode.gif")
    summary["report"] = text
    print(text)
    return summary


def record_episode_gif(
    cfg: Mapping[str, Any], spec: MethodSpec, res: EvaluationResult, classifier, path: Path
) -> Path:
    """Re-run ``spec`` on the evaluation routes (map and fields of ``res``) and write env
    ``plots.gif_episode`` as a GIF."""
    p = cfg["plots"]
    index, max_frames = int(p["gif_episode"]), int(p["gif_max_frames"])
    occ, fields = res.occ_map, res.fields
    episodes = int(cfg["episodes"])
    env, policy = build_env_and_policy(
        cfg, spec, episodes, int(cfg["seed"]), occ, fields, classifier
    )
    nav = nav_env_of(env)
    every = max(1, math.ceil(nav.episode_cfg.max_steps / max_frames))
    td = env.reset()
    frames = [render_env(nav, index, zoom=5.0, title=spec.name)]
    with (
        set_exploration_type(ExplorationType.DETERMINISTIC),
        torch.no_grad(),
        tqdm(desc=f"gif {spec.name}", unit="step", disable=not cfg["progress"]) as bar,
    ):
        for step in range(1, nav.episode_cfg.max_steps + 1):
            td = env.step(policy(td))["next"]
            bar.update(1)
            done = bool(td["done"].reshape(-1)[index])
            if done or step % every == 0:
                frames.append(render_env(nav, index, zoom=5.0, title=spec.name))
            if done:
                break
    return save_episode(frames, path, fps=1.0 / (nav.episode_cfg.dt * every))


def _write_records_csv(records: list[dict], path: Path) -> None:
    scalar = [k for k, v in records[0].items() if not isinstance(v, list)]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=scalar, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(records)
