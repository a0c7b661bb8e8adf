"""Stage ddqn: the DDQN tuner on NavEnv + the frozen world model -> :class:`DDQNTrainer` ->
learning curves (training returns; the greedy tuner on fixed held-out routes every
``ddqn.curve.every`` frames, beside Default and, with the ``baselines`` input, the best fixed set
and the tuned oracle on the same routes) and the greedy report. A stage folder that holds a
checkpoint is resumed."""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ptdrl.config import bind
from ptdrl.envs.factory import check_nav_config
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.evaluation.protocol import MethodSpec
from ptdrl.evaluation.report import GreedyCurve, greedy_report
from ptdrl.params import inline_parameter_config, parameter_sets_from_config
from ptdrl.policies.learned import CHECKPOINT, load_q_actor
from ptdrl.stages import artifact
from ptdrl.stages.baselines import RESULT as BASELINES
from ptdrl.stages.baselines import load_baselines
from ptdrl.training.ddqn import DDQNConfig, DDQNTrainer
from ptdrl.training.loop import LOGGERS
from ptdrl.training.mdnrnn import CHECKPOINT as MDNRNN_CHECKPOINT
from ptdrl.training.plots import plot_greedy_curve, plot_learning_curve
from ptdrl.training.vae import CHECKPOINT as VAE_CHECKPOINT
from ptdrl.tuner.env import TunerConfig, load_env_world_model, make_tuner_env
from ptdrl.tuner.inference import tuner_record

log = logging.getLogger(__name__)

# Observations the DDQN loop never reads (the state holds what the tuner sees).
UNUSED_IN_TRAINING = ("costmap", "scan")


NAME = "ddqn"
INPUTS = ("vae", "mdnrnn", "baselines")  # baselines optional: the learning curve's lines
# Keys of the ddqn section that configure the stage around the algorithm (DDQNConfig binds the rest).
STAGE_KEYS = ("num_envs", "logger", "report", "curve", "num_threads")


@dataclass(frozen=True)
class ReportConfig:
    """``ddqn.report``: the greedy tuner against a fixed baseline on paired routes."""

    episodes: int  # routes (0: no report)
    seed: int  # route / crowd seed
    baseline: str  # the params option of the fixed set(s) to compare with


@dataclass(frozen=True)
class CurveConfig:
    """``ddqn.curve``: the greedy tuner on fixed held-out routes during training."""

    every: int  # frames between evaluations (0: none); also one at the end
    episodes: int  # routes
    seed: int  # their seed: neither training's nor the report's nor the evaluation's

    def __post_init__(self) -> None:
        if self.every < 0 or self.episodes < 1:
            raise ValueError(
                f"config 'ddqn.curve': need every >= 0 and episodes >= 1, got {self.every}, "
                f"{self.episodes}"
            )


@dataclass(frozen=True)
class DDQNStageConfig:
    """The ``ddqn`` section (``conf/stage/ddqn.yaml``): the algorithm and the stage around it."""

    algo: DDQNConfig
    num_envs: int  # parallel NavEnvs of the collector
    logger: str | None  # TorchRL logger (LOGGERS; None or "": none)
    report: ReportConfig
    curve: CurveConfig
    num_threads: int

    def __post_init__(self) -> None:
        if self.num_envs < 1 or (self.logger or "") not in LOGGERS or self.report.episodes < 0:
            raise ValueError(
                f"config 'ddqn': need num_envs >= 1, logger in {LOGGERS}, report.episodes >= 0; "
                f"got {self.num_envs}, {self.logger!r}, {self.report.episodes}"
            )


def check(cfg: Mapping[str, Any]) -> DDQNStageConfig:
    """The bound ``ddqn`` section (errors name the key), before anything runs."""
    check_nav_config(cfg)
    bind(TunerConfig, cfg["tuner"], "tuner")
    section = cfg[NAME]
    algo = DDQNConfig.from_mapping({k: v for k, v in section.items() if k not in STAGE_KEYS})
    stage = bind(
        DDQNStageConfig, {k: section[k] for k in STAGE_KEYS if k in section} | {"algo": algo}, NAME
    )
    parameter_sets_from_config(stage.report.baseline)  # the report's baseline exists
    return stage


def curve_baselines(cfg: Mapping[str, Any], inputs: Mapping[str, Path]) -> dict[str, MethodSpec]:
    """The learning curve's horizontal lines: Default, and with the ``baselines`` input the best
    fixed set and the tuned oracle (tuned for the run's ``reward.w``)."""
    lines = {"Default": MethodSpec("Default", "fixed", set_name="default")}
    if inputs.get("baselines"):
        tuned = load_baselines(artifact(inputs, "baselines", BASELINES), float(cfg["reward"]["w"]))
        best = str(tuned["best_fixed"]["set"])
        lines[f"Best fixed ({best})"] = MethodSpec("best", "fixed", set_name=best)
        sets = {k: str(v) for k, v in tuned["tuned_oracle"]["sets"].items()}
        lines["Tuned oracle"] = MethodSpec("tuned", "appld_oracle", context_sets=sets)
    return lines


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Train (or resume, when ``out_dir`` holds a checkpoint) and report; returns the summary
    figures (frames, updates, episodes, frames/s, the greedy report)."""
    c = check(cfg)
    algo = c.algo
    torch.set_num_threads(c.num_threads)
    out = Path(out_dir)
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    world_model = load_env_world_model(
        cfg,
        artifact(inputs, "vae", VAE_CHECKPOINT),
        artifact(inputs, "mdnrnn", MDNRNN_CHECKPOINT),
        algo.compile,
    )

    def make_env(seed: int):
        return make_tuner_env(
            cfg,
            world_model,
            c.num_envs,
            seed,
            occ,
            fields,
            drop_keys=UNUSED_IN_TRAINING,
            decision_period=int(cfg["tuner"]["decision_period"]),
        )

    curve = None
    if c.curve.every > 0:
        curve = GreedyCurve(
            cfg,
            world_model,
            c.curve.episodes,
            c.curve.seed,
            occ,
            fields,
            curve_baselines(cfg, inputs),
            inline_parameter_config(["all"]),
        )
    trainer = DDQNTrainer(
        make_env,
        algo,
        out,
        logger=c.logger or "",
        progress=bool(cfg["progress"]),
        device=cfg["env"]["device"],
        tuner=tuner_record(cfg, world_model.state, world_model.encoder_bf16),
        greedy_eval=curve,
        eval_every=c.curve.every,
    )
    resume = (out / CHECKPOINT).is_file()
    if resume:
        log.info(f"[ddqn] resuming {out / CHECKPOINT}")
    result = trainer.train(resume=resume)
    plot_learning_curve(result.episodes, result.history, out / "learning_curve.png")
    if curve is not None and result.greedy:
        lines = curve.lines()
        (out / "greedy_lines.json").write_text(json.dumps(lines, indent=1))
        plot_greedy_curve(result.greedy, lines, float(cfg["reward"]["w"]), out / "greedy_curve.png")
    fps = sorted(h["fps"] for h in result.history)
    summary = {
        "frames": result.counters.frames,
        "updates": result.counters.updates,
        "episodes": result.counters.episodes,
        "train_wall_s": result.counters.elapsed_s,
        "median_fps": fps[len(fps) // 2] if fps else float("nan"),
        "mean_fps": result.counters.frames / max(result.counters.elapsed_s, 1e-9),
        "checkpoint": str(out / CHECKPOINT),
    }
    log.info(
        f"DDQN: {summary['frames']} frames, {summary['updates']} updates, "
        f"{summary['episodes']} episodes, {summary['mean_fps']:.0f} frames/s "
        f"(median batch {summary['median_fps']:.0f})"
    )
    report = c.report
    if report.episodes > 0:
        actor = load_q_actor(out / CHECKPOINT, cfg["env"]["device"])
        baseline = parameter_sets_from_config(report.baseline)
        summary["report"] = greedy_report(
            cfg,
            world_model,
            actor,
            baseline,
            out,
            report.episodes,
            report.seed,
            occ,
            fields,
            progress=bool(cfg["progress"]),
        )
        log.info(summary["report"])
    return summary
