"""Stage applr: the APPLR-style continuous baseline, TD3 over the DWA's parameters themselves
(``applr.ranges``), on NavEnv + the same frozen world model and state as PTDRL ->
:class:`~ptdrl.training.td3.TD3Trainer` -> its learning curve. Off in the pipeline unless
``applr.enabled``; the evaluate stage then rolls it out as ``APPLR`` beside the other methods. A
stage folder that holds a checkpoint is resumed."""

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
from ptdrl.evaluation.report import GreedyCurve
from ptdrl.params import ParamRanges, inline_parameter_config, param_ranges_from_config
from ptdrl.policies.learned import CHECKPOINT
from ptdrl.stages import artifact
from ptdrl.stages.ddqn import CurveConfig, curve_baselines
from ptdrl.training.loop import LOGGERS
from ptdrl.training.mdnrnn import CHECKPOINT as MDNRNN_CHECKPOINT
from ptdrl.training.plots import plot_greedy_curve, plot_learning_curve
from ptdrl.training.td3 import TD3Config, TD3Trainer
from ptdrl.training.vae import CHECKPOINT as VAE_CHECKPOINT
from ptdrl.tuner.env import TunerConfig, load_env_world_model, make_tuner_env
from ptdrl.tuner.inference import tuner_record

log = logging.getLogger(__name__)

NAME = "applr"
INPUTS = ("vae", "mdnrnn", "baselines")  # baselines optional: the learning curve's lines
# Keys of the applr section that configure the stage around the algorithm (TD3Config binds the rest).
STAGE_KEYS = ("enabled", "num_envs", "logger", "num_threads", "ranges", "curve")
UNUSED_IN_TRAINING = ("costmap", "scan")  # observations the loop never reads


@dataclass(frozen=True)
class APPLRStageConfig:
    """The ``applr`` section (``conf/stage/applr.yaml``): the algorithm and the stage around it."""

    algo: TD3Config
    enabled: bool
    num_envs: int
    logger: str | None
    num_threads: int
    ranges: ParamRanges
    curve: CurveConfig  # the greedy tuner on the DDQN curve's held-out routes (ddqn.curve's)

    def __post_init__(self) -> None:
        if self.num_envs < 1 or (self.logger or "") not in LOGGERS or self.num_threads < 1:
            raise ValueError(
                f"config 'applr': need num_envs >= 1, logger in {LOGGERS}, num_threads >= 1; "
                f"got {self.num_envs}, {self.logger!r}, {self.num_threads}"
            )


def check(cfg: Mapping[str, Any]) -> APPLRStageConfig:
    """The bound ``applr`` section (errors name the key), before anything runs."""
    check_nav_config(cfg)
    bind(TunerConfig, cfg["tuner"], "tuner")
    section = cfg[NAME]
    algo = TD3Config.from_mapping({k: v for k, v in section.items() if k not in STAGE_KEYS})
    ranges = param_ranges_from_config(section.get("ranges"), "config 'applr.ranges'")
    return APPLRStageConfig(
        algo=algo,
        enabled=bool(section["enabled"]),
        num_envs=int(section["num_envs"]),
        logger=section["logger"],
        num_threads=int(section["num_threads"]),
        ranges=ranges,
        curve=bind(CurveConfig, section["curve"], "applr.curve"),
    )


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Train (or resume, when ``out_dir`` holds a checkpoint); returns the summary figures
    (frames, updates, episodes, frames/s; ``{"enabled": false}`` when the stage is off)."""
    c = check(cfg)
    if not c.enabled:
        return {"enabled": False}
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
            param_ranges=c.ranges,
            decision_period=int(cfg["tuner"]["decision_period"]),
        )

    curve = None
    if c.curve.every > 0:  # the DDQN's probe: the same routes and lines, for one picture of both
        curve = GreedyCurve(
            cfg,
            world_model,
            c.curve.episodes,
            c.curve.seed,
            occ,
            fields,
            curve_baselines(cfg, inputs),
            inline_parameter_config(["all"]),
            param_ranges=c.ranges,
        )
    record = tuner_record(cfg, world_model.state, world_model.encoder_bf16)
    record["param_ranges"] = c.ranges.as_dict()
    trainer = TD3Trainer(
        make_env,
        algo,
        out,
        logger=c.logger or "",
        progress=bool(cfg["progress"]),
        device=cfg["env"]["device"],
        tuner=record,
        greedy_eval=curve,
        eval_every=c.curve.every,
    )
    resume = (out / CHECKPOINT).is_file()
    if resume:
        log.info(f"[applr] resuming {out / CHECKPOINT}")
    result = trainer.train(resume=resume)
    plot_learning_curve(
        result.episodes, result.history, out / "learning_curve.png", title="APPLR (TD3)"
    )
    if curve is not None and result.greedy:
        lines = curve.lines()
        (out / "greedy_lines.json").write_text(json.dumps(lines, indent=1))
        plot_greedy_curve(result.greedy, lines, float(cfg["reward"]["w"]), out / "greedy_curve.png")
    fps = sorted(h["fps"] for h in result.history)
    summary = {
        "enabled": True,
        "frames": result.counters.frames,
        "updates": result.counters.updates,
        "episodes": result.counters.episodes,
        "train_wall_s": result.counters.elapsed_s,
        "median_fps": fps[len(fps) // 2] if fps else float("nan"),
        "mean_fps": result.counters.frames / max(result.counters.elapsed_s, 1e-9),
        "checkpoint": str(out / CHECKPOINT),
    }
    log.info(
        f"APPLR (TD3): {summary['frames']} frames, {summary['updates']} updates, "
        f"{summary['episodes']} episodes, {summary['mean_fps']:.0f} frames/s"
    )
    return summary
