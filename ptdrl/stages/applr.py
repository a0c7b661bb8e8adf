"""Stage applr: the APPLR-style continuous baseline, TD3 over the DWA's parameters themselves
(``applr.ranges``), on NavEnv + the same frozen world model and state as PTDRL ->
:class:`~ptdrl.training.td3.TD3Trainer` -> its learning curve. Off in the pipeline unless
``applr.enabled``; the evaluate stage then rolls it out as ``APPLR`` beside the other methods. A
stage folder that holds a checkpoint is resumed."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptdrl.config import bind
from ptdrl.envs.factory import check_nav_config
from ptdrl.params import ParamRanges, param_ranges_from_config
from ptdrl.policies.learned import CHECKPOINT
from ptdrl.stages.tuner_training import CurveConfig, finish_training, tuner_setup
from ptdrl.threads import use_threads
from ptdrl.training.loop import check_logger
from ptdrl.training.td3 import TD3Config, TD3Trainer
from ptdrl.tuner.env import TunerConfig
from ptdrl.tuner.inference import tuner_record

log = logging.getLogger(__name__)

NAME = "applr"
INPUTS = ("vae", "mdnrnn", "baselines")  # baselines optional: the learning curve's lines
# Keys of the applr section that configure the stage around the algorithm (TD3Config binds the rest).
STAGE_KEYS = ("enabled", "num_envs", "logger", "num_threads", "follow_load", "ranges", "curve")


@dataclass(frozen=True)
class APPLRStageConfig:
    """The ``applr`` section (``conf/stage/applr.yaml``): the algorithm and the stage around it."""

    algo: TD3Config
    enabled: bool
    num_envs: int
    logger: str | None
    num_threads: int  # torch intra-op threads (with follow_load: at most)
    follow_load: bool  # fewer threads while other processes keep cores busy (ptdrl/threads.py)
    ranges: ParamRanges
    curve: CurveConfig  # the greedy tuner on the DDQN curve's held-out routes (ddqn.curve's)

    def __post_init__(self) -> None:
        check_logger(self.logger, "applr.logger")
        if self.num_envs < 1 or self.num_threads < 1:
            raise ValueError(
                f"config 'applr': need num_envs >= 1 and num_threads >= 1; "
                f"got {self.num_envs}, {self.num_threads}"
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
        follow_load=bool(section["follow_load"]),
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
    use_threads(c.num_threads, c.follow_load, NAME)
    out = Path(out_dir)
    frames = (algo.total_frames, algo.steps_per_batch)
    setup = tuner_setup(cfg, inputs, c.num_envs, algo.compile, c.curve, frames, c.ranges)
    record = tuner_record(cfg, setup.world_model.state, setup.world_model.encoder_bf16)
    record["param_ranges"] = c.ranges.as_dict()
    trainer = TD3Trainer(
        setup.make_env,
        algo,
        out,
        logger=c.logger or "",
        progress=bool(cfg["progress"]),
        device=cfg["env"]["device"],
        tuner=record,
        greedy_eval=setup.curve,
        eval_every=c.curve.every,
    )
    resume = (out / CHECKPOINT).is_file()
    if resume:
        log.info(f"[applr] resuming {out / CHECKPOINT}")
    summary = finish_training(cfg, trainer.train(resume=resume), setup, out, "APPLR (TD3)")
    return {"enabled": True, **summary}
