"""Stage evaluate: methods from config -> paired rollouts -> tables, CSV/JSON, plots.

The methods: the baseline families of ``evaluate.baselines``, PTDRL from the ``ddqn`` (+ ``vae``,
``mdnrnn``) inputs when given (named ``PTDRL-<number of sets>``, the sets of ``params``), every
entry of ``evaluate.ptdrl`` (checkpoint files of other runs), and the continuous TD3 tuner of the
``applr`` input when that stage trained one (``APPLR``). APPLD needs the ``appld`` input; the
best fixed set and the tuned oracle (families ``best_fixed``, ``tuned_oracle``) the ``baselines``
input, tuned for the run's ``reward.w``. A family whose input is missing is left out.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ptdrl.config import bind, require
from ptdrl.envs.factory import check_nav_config
from ptdrl.envs.world.build import check_map_configs
from ptdrl.envs.world.pool import evaluation_map_configs, map_labels
from ptdrl.evaluation.episode_gif import EpisodeGif
from ptdrl.evaluation.plots import plot_trajectories, plot_value_function
from ptdrl.evaluation.protocol import (
    BATCHABLE,
    MethodSpec,
    RolloutCache,
    evaluation_setup,
    run_evaluation,
)
from ptdrl.evaluation.rollout import write_records_csv
from ptdrl.evaluation.tables import (
    barn_table,
    mean_params_table,
    outcome_table,
    paired_table,
    per_map_table,
    table_ii,
    usage_table,
)
from ptdrl.evaluation.workers import RolloutPool, resolve_workers
from ptdrl.io import atomic_write_json, atomic_write_text
from ptdrl.params import inline_parameter_config, parameter_sets_from_config
from ptdrl.policies.continuous import load_param_actor
from ptdrl.policies.learned import (
    BEST_CURVE,
    CheckpointError,
    load_q_ensemble,
    policy_state_kind,
)
from ptdrl.policies.learned import CHECKPOINT as DDQN_CHECKPOINT
from ptdrl.provenance import git_state
from ptdrl.stages import artifact, nav_config
from ptdrl.stages.baselines import RESULT as BASELINES
from ptdrl.stages.baselines import load_baselines
from ptdrl.training.context_classifier import CHECKPOINT as CLASSIFIER
from ptdrl.training.mdnrnn import CHECKPOINT as MDNRNN_CHECKPOINT
from ptdrl.training.vae import CHECKPOINT as VAE_CHECKPOINT
from ptdrl.tuner.env import TunerConfig, load_world_model

log = logging.getLogger(__name__)

ROLLOUT_CACHE = "rollouts"  # under the pipeline's stages_dir: the baselines' rollouts, shared


def build_methods(cfg: Mapping[str, Any]) -> list[MethodSpec]:
    """Baselines of ``cfg['baselines']`` then every ``cfg['ptdrl']`` entry (``params``: the
    ``params`` config it was trained with, an option name such as ``ptdrl8`` or a mapping)."""
    methods: list[MethodSpec] = []
    families = list(cfg["baselines"])
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        raise ValueError(f"config 'baselines': unknown families {unknown}")
    if "default" in families:
        methods.append(MethodSpec("Default", "fixed", set_name=str(cfg["default_set"])))
    ctx_sets = {k: str(v) for k, v in cfg["appld"]["context_sets"].items()}
    if "appld" in families and cfg.get("classifier"):
        methods.append(MethodSpec("APPLD", "appld", context_sets=ctx_sets))
    if "appld_oracle" in families:
        methods.append(MethodSpec("APPLD-oracle", "appld_oracle", context_sets=ctx_sets))
    tuned = cfg.get("tuned")  # the baselines stage's choices (baselines.json), if given
    if "best_fixed" in families and tuned:
        best = str(tuned["best_fixed"]["set"])
        methods.append(MethodSpec(f"Best fixed ({best})", "fixed", set_name=best))
    if "tuned_oracle" in families and tuned:
        sets = {k: str(v) for k, v in tuned["tuned_oracle"]["sets"].items()}
        methods.append(MethodSpec(TUNED_ORACLE, "appld_oracle", context_sets=sets))
    for i, entry in enumerate(cfg.get("ptdrl") or []):
        missing = [k for k in ("name", "ddqn", "vae", "mdnrnn") if not entry.get(k)]
        if missing or not (entry.get("params") or entry.get("sets")):
            raise ValueError(f"config 'ptdrl[{i}]': missing {missing or ['params (or sets)']}")
        if entry.get("sets"):
            sets = tuple(str(s) for s in entry["sets"])
        else:
            sets = parameter_sets_from_config(entry["params"]).names
        fallback = dict(entry.get("fallback") or {})
        if fallback and set(fallback) != {"set", "margin"}:
            raise ValueError(
                f"config 'ptdrl[{i}].fallback': needs exactly 'set' and 'margin', got {fallback}"
            )
        if fallback.get("set") == "best_fixed":  # the baselines stage's choice
            if not tuned:
                raise ValueError(f"config 'ptdrl[{i}].fallback': best_fixed needs inputs.baselines")
            fallback["set"] = tuned["best_fixed"]["set"]
        methods.append(
            MethodSpec(
                str(entry["name"]),
                "ptdrl",
                sets=tuple(sets),
                ddqn=str(entry["ddqn"]),
                vae=str(entry["vae"]),
                mdnrnn=str(entry["mdnrnn"]),
                fallback_set=str(fallback["set"]) if fallback else None,
                fallback_margin=float(fallback["margin"]) if fallback else 0.0,
                ensemble=tuple(str(path) for path in entry.get("ensemble") or ()),
            )
        )
    applr = cfg.get("applr_policy")  # the applr stage's TD3 tuner ({td3, vae, mdnrnn}), if given
    if applr:
        methods.append(MethodSpec("APPLR", "applr", **{k: str(applr[k]) for k in APPLR_FILES}))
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


def env_parameter_config(cfg: Mapping[str, Any]) -> dict:
    """The ``params`` config (inline) of every evaluation env: the sets of the option
    ``env_params``, then those of each PTDRL entry's ``params`` that it lacks (with ``params=user``:
    the user's sets). A PTDRL set named like one of ``env_params`` must have its values."""
    trained = [e["params"] for e in cfg.get("ptdrl") or [] if e.get("params") and not e.get("sets")]
    env = cfg["env_params"]  # an option's name or a mapping (conf/preset/barn.yaml)
    return inline_parameter_config([env if isinstance(env, Mapping) else str(env), *trained])


NAME = "evaluate"
INPUTS = ("vae", "mdnrnn", "ddqn", "applr", "appld", "baselines")  # all optional (see the module)
# evaluate.ddqn_weights: the file of the ddqn input's run folder that PTDRL loads
WEIGHTS = {"last": DDQN_CHECKPOINT, "best_curve": BEST_CURVE}
APPLR_FILES = ("td3", "vae", "mdnrnn")
FAMILIES = ("default", "appld", "appld_oracle", "best_fixed", "tuned_oracle", "random", "fixed")
TUNED_ORACLE = "Tuned oracle"


@dataclass(frozen=True)
class RandomSwitchConfig:
    """``evaluate.random``: random switching among ``sets``, each held U{min_hold..max_hold}."""

    sets: tuple[str, ...]
    min_hold: int
    max_hold: int

    def __post_init__(self) -> None:
        require(
            f"{NAME}.random",
            self,
            {
                "sets": (len(self.sets) > 0, "a non-empty list of set names"),
                "min_hold": (self.min_hold >= 1, ">= 1 step"),
                "max_hold": (self.max_hold >= self.min_hold, ">= min_hold"),
            },
        )


@dataclass(frozen=True)
class ContextSetsConfig:
    """``evaluate.appld``: APPLD's set per context."""

    context_sets: dict[str, str]


@dataclass(frozen=True)
class PlotsConfig:
    """``evaluate.plots``."""

    methods: tuple[str, ...] | None  # rows of the value-function figure (None: the defaults)
    trajectory_episodes: tuple[int, ...]
    gif_method: str | None  # None: the first PTDRL; "": no GIF
    gif_episode: int
    gif_max_frames: int


@dataclass(frozen=True)
class EvaluateConfig:
    """The ``evaluate`` section (``conf/stage/evaluate.yaml``)."""

    episodes: int  # paired routes per method (per map)
    maps: dict | None  # several maps (ptdrl.envs.world.pool.evaluation_map_configs), None: one
    seed: int
    env_params: Any  # a params option (name) or a params mapping
    w_values: tuple[float, ...]
    baselines: tuple[str, ...]  # FAMILIES
    ptdrl: list  # more PTDRL policies: {name, ddqn, vae, mdnrnn, params | sets}
    default_set: str
    fixed_sets: tuple[str, ...]
    random: RandomSwitchConfig
    appld: ContextSetsConfig
    plots: PlotsConfig
    num_threads: int
    workers: int | str  # rollout processes: "auto" (one per core) or a count
    ddqn_weights: str | None = None  # WEIGHTS: the ddqn input's file; None: last
    batch_methods: bool | str = "auto"  # one batched rollout of all but APPLR: batches_methods

    def __post_init__(self) -> None:
        resolve_workers(self.workers, 1, "evaluate.workers")
        require(
            NAME,
            self,
            {
                "num_threads": (self.num_threads >= 1, ">= 1"),
                "w_values": (
                    len(self.w_values) > 0 and all(math.isfinite(w) for w in self.w_values),
                    "a non-empty list of finite numbers",
                ),
            },
        )
        if self.batch_methods not in (True, False, "auto"):
            raise ValueError(
                f"config 'evaluate.batch_methods': true, false or auto, got {self.batch_methods!r}"
            )
        if self.ddqn_weights not in (None, *WEIGHTS):
            raise ValueError(
                f"config 'evaluate.ddqn_weights': one of {sorted(WEIGHTS)} or null, got "
                f"{self.ddqn_weights!r}"
            )
        unknown = sorted(set(self.baselines) - set(FAMILIES))
        if unknown or self.episodes < 1:
            raise ValueError(
                f"config 'evaluate': need episodes >= 1 and baselines among {FAMILIES}; got "
                f"{self.episodes}, unknown {unknown}"
            )


def check(cfg: Mapping[str, Any], inputs: Mapping[str, Path] | None = None) -> EvaluateConfig:
    """The bound ``evaluate`` section, checked before any rollout: every key's type, the
    checkpoint files of ``evaluate.ptdrl`` and of ``inputs`` (when given) exist, are readable
    and fit together (:func:`check_policies`)."""
    check_nav_config(cfg)
    bind(TunerConfig, cfg["tuner"], "tuner")
    c = bind(EvaluateConfig, {"maps": None, **cfg[NAME]}, NAME)
    check_map_configs(evaluation_map_configs(cfg["map"], c.maps), "config 'evaluate.maps'")
    # The evaluation envs' sets: a user set named like a library set with other values fails here.
    env_params = env_parameter_config(
        dict(cfg[NAME]) | {"ptdrl": [*c.ptdrl, {"params": cfg["params"]}]}
    )
    have = parameter_sets_from_config(env_params).names
    named = {"default_set": [c.default_set] if "default" in c.baselines else []}
    named["random.sets"] = list(c.random.sets) if "random" in c.baselines else []
    named["fixed_sets"] = list(c.fixed_sets) if "fixed" in c.baselines else []
    for key, sets in named.items():
        if missing := sorted(set(sets) - set(have)):
            raise ValueError(
                f"config 'evaluate.{key}': {missing} are not sets of the evaluation envs {list(have)}"
            )
    for i, entry in enumerate(c.ptdrl):
        for key in ("ddqn", "vae", "mdnrnn"):
            if entry.get(key) and not Path(entry[key]).is_file():
                raise FileNotFoundError(f"config 'evaluate.ptdrl[{i}].{key}': no file {entry[key]}")
        for j, path in enumerate(entry.get("ensemble") or ()):
            if not Path(path).is_file():
                raise FileNotFoundError(
                    f"config 'evaluate.ptdrl[{i}].ensemble[{j}]': no file {path}"
                )
    if inputs:
        names = {
            "appld": CLASSIFIER,
            "ddqn": WEIGHTS[c.ddqn_weights or "last"],
            "vae": VAE_CHECKPOINT,
            "mdnrnn": MDNRNN_CHECKPOINT,
        }
        for stage, filename in names.items():
            if inputs.get(stage):
                artifact(inputs, stage, filename)
        if inputs.get("baselines"):
            load_baselines(artifact(inputs, "baselines", BASELINES), float(cfg["reward"]["w"]))
    check_policies(cfg, c, inputs or {})
    if (files := applr_files(inputs or {})) is not None:
        policy = load_param_actor(files["td3"])
        world_model = load_world_model(files["vae"], files["mdnrnn"], "cpu", state=policy.state)
        world_model.scan_beams = int(cfg["lidar"]["num_beams"])
        width = policy.actor.module[0][0].in_features  # Actor: [MLP, Tanh]; the MLP's first
        if width != world_model.state_dim:
            raise CheckpointError(
                f"{files['td3']}: the actor reads a state of {width} values, the world model "
                f"here gives {world_model.state_dim}: a checkpoint of another world model"
            )
    return c


def applr_files(inputs: Mapping[str, str | Path]) -> dict[str, Path] | None:
    """The continuous tuner of the ``applr`` input (its TD3 checkpoint, with the ``vae`` and
    ``mdnrnn`` inputs), or ``None``: no input, or the applr stage was off (no checkpoint)."""
    if not inputs.get("applr"):
        return None
    folder = Path(inputs["applr"])
    td3 = folder / DDQN_CHECKPOINT if folder.is_dir() else folder
    if not td3.is_file():
        return None
    return {
        "td3": td3,
        "vae": artifact(inputs, "vae", VAE_CHECKPOINT),
        "mdnrnn": artifact(inputs, "mdnrnn", MDNRNN_CHECKPOINT),
    }


def check_policies(
    cfg: Mapping[str, Any], c: EvaluateConfig, inputs: Mapping[str, str | Path]
) -> None:
    """Read the checkpoints of every PTDRL policy (``inputs.ddqn`` with its VAE and MDN-RNN, each
    ``evaluate.ptdrl`` entry) and check that they fit together: the Q-network reads the world
    model's state and chooses among the policy's sets. A truncated file or a checkpoint of
    another run fails here, at launch, instead of after the baselines' rollouts."""
    policies = []
    if inputs.get("ddqn"):
        files = [
            artifact(inputs, stage, name)
            for stage, name in (
                ("ddqn", WEIGHTS[c.ddqn_weights or "last"]),
                ("vae", VAE_CHECKPOINT),
                ("mdnrnn", MDNRNN_CHECKPOINT),
            )
        ]
        policies.append(([files[0]], *files[1:], len(parameter_sets_from_config(cfg["params"]))))
    for entry in c.ptdrl:
        if not all(entry.get(k) for k in ("ddqn", "vae", "mdnrnn")):
            continue  # (build_methods names what is missing)
        if entry.get("sets"):
            num_sets = len(entry["sets"])
        elif entry.get("params"):
            num_sets = len(parameter_sets_from_config(entry["params"]))
        else:
            continue
        ddqns = [entry["ddqn"], *(entry.get("ensemble") or ())]
        policies.append((ddqns, entry["vae"], entry["mdnrnn"], num_sets))
    for ddqns, vae, mdnrnn, num_sets in policies:
        world_model = load_world_model(vae, mdnrnn, "cpu", state=policy_state_kind(ddqns[0]))
        world_model.scan_beams = int(cfg["lidar"]["num_beams"])  # (the state "scan")
        load_q_ensemble(ddqns, "cpu", world_model.state_dim, num_sets)


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Evaluate the methods of ``cfg`` and ``inputs`` (see the module) and write ``results.md``,
    ``results.json``, ``records.csv``, ``value_function_w*.png``, ``trajectories.png`` and
    ``episode.gif`` into ``out_dir``; returns the summary (tables as text)."""
    torch.set_num_threads(check(cfg, inputs).num_threads)
    c = cfg[NAME]
    ecfg = nav_config(cfg) | dict(c) | {"progress": bool(cfg["progress"])}
    ecfg["classifier"] = str(artifact(inputs, "appld", CLASSIFIER)) if inputs.get("appld") else None
    if inputs.get("baselines"):
        path = artifact(inputs, "baselines", BASELINES)
        ecfg["tuned"] = load_baselines(path, float(cfg["reward"]["w"]))
    ptdrl = list(c.get("ptdrl") or [])
    if inputs.get("ddqn"):
        trained = parameter_sets_from_config(cfg["params"])
        entry = {"name": f"PTDRL-{len(trained)}", "params": cfg["params"]}
        weights = WEIGHTS[c.get("ddqn_weights") or "last"]
        entry["ddqn"] = str(artifact(inputs, "ddqn", weights))
        entry["vae"] = str(artifact(inputs, "vae", VAE_CHECKPOINT))
        entry["mdnrnn"] = str(artifact(inputs, "mdnrnn", MDNRNN_CHECKPOINT))
        ptdrl.insert(0, entry)
    ecfg["ptdrl"] = ptdrl
    if (files := applr_files(inputs)) is not None:
        ecfg["applr_policy"] = {k: str(v) for k, v in files.items()}
    if cfg.get("stages_dir"):  # the pipeline: jobs of a sweep share the baselines' rollouts
        ecfg["rollout_cache"] = str(Path(cfg["stages_dir"]) / ROLLOUT_CACHE)
    return evaluate(ecfg, out_dir)


def batches_methods(cfg: Mapping[str, Any]) -> bool:
    """Whether the evaluation rolls its methods out in one batch (``evaluate.batch_methods``;
    ``auto``: on a GPU). The records are the same either way. On the project's 2-core CPU the
    batch was not faster than one worker process per method
    (``docs/results/2026-12-25_batched_evaluation``): its envs whose episode has ended still
    step in the world until the batch's longest episode ends, and the GIF is drawn while the
    batch waits; on a GPU one batch of 490 envs replaces 7 rollouts of 70."""
    value = cfg["batch_methods"]
    if value == "auto":
        return torch.device(cfg["env"]["device"]).type == "cuda"
    return bool(value)


def rollout_cache(cfg: Mapping[str, Any]) -> RolloutCache | None:
    """The cache of ``cfg['rollout_cache']`` (a folder) for this evaluation, or ``None``: also
    when the code has uncommitted changes or is not a git checkout (the key holds the commit)."""
    if not cfg.get("rollout_cache"):
        return None
    git = git_state()
    if not git["commit"] or git["dirty"]:
        log.info("[evaluate] rollout cache off: the code is not a clean git checkout")
        return None
    return RolloutCache.for_evaluation(
        cfg["rollout_cache"],
        cfg,
        int(cfg["episodes"]),
        int(cfg["seed"]),
        [float(w) for w in cfg["w_values"]],
        str(git["commit"]),
        cfg.get("classifier"),
    )


def _maps_heading(maps: list[Mapping[str, Any]]) -> str:
    if len(maps) > 1:
        labels = map_labels(maps)
        return f"{len(maps)} maps ({labels[0]} ... {labels[-1]})"
    m = maps[0]
    return f"map {m.get('path') or m['kind'] + ' seed ' + str(m.get('seed'))}"


def _evaluate_map(
    cfg: Mapping[str, Any],
    methods: list[MethodSpec],
    classifier: Any,
    w_values: list[float],
    gif: EpisodeGif | None,
    pool: RolloutPool,
) -> Any:
    """Every method's rollouts on the routes of ``cfg``'s map, in ``pool``'s workers: given this
    map's setup if the pool is waiting for one (an evaluation of one map), else through a view
    whose tasks carry it (several maps)."""
    episodes, seed = int(cfg["episodes"]), int(cfg["seed"])
    setup = evaluation_setup(cfg, episodes, seed, classifier)
    if pool.deferred:
        pool.provide(setup)
    else:
        pool = pool.on(setup)
    return run_evaluation(
        cfg,
        methods,
        episodes,
        seed,
        w_values,
        classifier,
        bool(cfg["progress"]),
        rollout_cache(cfg),
        pool,
        gif,
        batches_methods(cfg),
    )


def evaluate(cfg: Mapping[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Evaluate every method of ``cfg`` (the NavEnv groups, the ``evaluate`` section's keys,
    ``classifier`` and ``ptdrl`` with absolute paths) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = dict(cfg) | {"params": env_parameter_config(cfg)}
    methods = build_methods(cfg)
    names = [m.name for m in methods]
    ptdrl = [m.name for m in methods if m.kind == "ptdrl"]
    unknown = sorted(set(cfg["plots"].get("methods") or ()) - set(names))
    if unknown:
        raise ValueError(
            f"config 'evaluate.plots.methods': {unknown} are not methods of this evaluation "
            f"({names})"
        )
    gif_method = cfg["plots"].get("gif_method")
    if gif_method is None:
        gif_method = ptdrl[0] if ptdrl else names[0]
    classifier = None
    if cfg.get("classifier"):
        from ptdrl.modules.context_classifier import load_context_classifier

        model = load_context_classifier(cfg["classifier"], cfg["env"]["device"])
        classifier = model.predict
    w_values = [float(w) for w in cfg["w_values"]]
    episodes = int(cfg["episodes"])
    p = cfg["plots"]
    gif = None
    if gif_method:  # (run_evaluation checks the method and the episode)
        gif = EpisodeGif(
            gif_method, out / "episode.gif", int(p["gif_episode"]), int(p["gif_max_frames"])
        )
    maps = evaluation_map_configs(cfg["map"], cfg.get("maps")) or [cfg["map"]]
    labels = map_labels(maps)
    records, res = [], None
    # The workers start now and import the rollout code (the protocol module, whose
    # roll_out_method they run) while this process builds the first map's setup (its goal
    # fields). One map: they get its setup once (provide); several: each task carries its
    # map's (pool.on).
    workers, threads = cfg["workers"], int(cfg["num_threads"])
    tasks = len(methods)  # rollouts: one per method, or one for all that share a batch
    if batches_methods(cfg):
        tasks = 1 + sum(m.kind not in BATCHABLE for m in methods)
    with RolloutPool.for_stage(
        None,
        workers,
        threads,
        tasks,
        NAME,
        deferred=len(maps) == 1,
        preload=(run_evaluation.__module__,),
    ) as pool:
        for k, map_cfg in enumerate(maps):  # (one map: the map group's, its records as they were)
            map_run = dict(cfg) | {"map": map_cfg}
            if len(maps) > 1:
                log.info("[evaluate] map %d/%d: %s", k + 1, len(maps), labels[k])
            got = _evaluate_map(
                map_run, methods, classifier, w_values, gif if k == 0 else None, pool
            )
            if len(maps) > 1:  # episodes numbered across the maps: the methods stay paired
                for r in got.records:
                    r["map"] = labels[k]
                    r["episode"] += k * episodes
            records += got.records
            res = res or got  # (the figures: the first map's)
    traces, env_sets = res.traces, res.param_sets
    simple = ("Default", "APPLD", "APPLD-oracle", "Random", TUNED_ORACLE, "APPLR")
    baselines = [n for n in names if n in simple or n.startswith("Best fixed")]
    attribution = "cls" if classifier is not None else "gt"
    sections = [
        f"# Evaluation: {cfg['episodes']} paired episodes per method (seed {cfg['seed']}, "
        f"{_maps_heading(maps)}, "
        f"{cfg['crowd']['num_humans']} humans, d = {cfg['reward']['d']} m)",
        "## Outcomes\n\n" + outcome_table(records, names, w_values),
    ]
    if len(maps) > 1:
        sections.append(
            f"## Per map (w = {w_values[0]:g}; figures and GIF: the first map)\n\n"
            + per_map_table(records, names, w_values[0])
        )
    summary: dict[str, Any] = {"methods": names, "tables": {}}
    if any("barn_score" in r for r in records):  # fixed routes with BARN's T_opt (map.routes)
        barn = barn_table(records, names, per_route=len(maps) == 1)
        sections.append("## BARN score\n\n" + barn)
        summary["tables"]["barn"] = barn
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
    if "APPLR" in names:
        sections.append(
            "## APPLR's parameters (mean over each episode's steps; mean and range over "
            "episodes)\n\n" + mean_params_table(records, ["APPLR"])
        )
    usage_methods = [n for n in (*ptdrl, "APPLD", "APPLD-oracle") if n in names]
    if usage_methods:
        sections.append(
            "## Parameter-set usage per ground-truth context\n\n"
            + usage_table(records, usage_methods, env_sets.names)
        )
    text = "\n\n".join(sections) + "\n"
    atomic_write_text(out / "results.md", text)
    atomic_write_json(out / "results.json", records, indent=1)
    write_records_csv(records, out / "records.csv")

    plot_methods = (
        cfg["plots"].get("methods")
        or [n for n in ("Default", "APPLD", *ptdrl, "APPLR") if n in names]
        or names[:1]
    )  # (an evaluation of other methods alone: the first of them)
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
    if len(eps) < len(cfg["plots"]["trajectory_episodes"]):
        log.warning(
            "[evaluate] plots.trajectory_episodes %s: only %s are among the %d episodes",
            list(cfg["plots"]["trajectory_episodes"]),
            eps,
            int(cfg["episodes"]),
        )
    if eps:
        plot_trajectories(
            res.occ_map, traces, plot_methods, eps, env_sets.names, out / "trajectories.png"
        )
    summary["report"] = text
    log.info(text)
    return summary
