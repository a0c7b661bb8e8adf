"""Stage ddqn: the DDQN tuner on NavEnv + the frozen world model -> :class:`DDQNTrainer` ->
learning curves (training returns; the greedy tuner on fixed held-out routes every
``ddqn.curve.every`` frames, beside Default and, with the ``baselines`` input, the best fixed set
and the tuned oracle on the same routes) and the greedy report. A stage folder that holds a
checkpoint is resumed."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptdrl.config import bind
from ptdrl.envs.factory import check_nav_config
from ptdrl.evaluation.report import greedy_report
from ptdrl.params import parameter_sets_from_config
from ptdrl.policies.learned import (
    CHECKPOINT,
    CheckpointError,
    load_q_actor,
    read_ddqn_checkpoint,
)
from ptdrl.stages.tuner_training import CurveConfig, finish_training, tuner_setup
from ptdrl.threads import use_threads
from ptdrl.training.ddqn import DDQNConfig, DDQNTrainer
from ptdrl.training.loop import check_logger
from ptdrl.tuner.env import TunerConfig
from ptdrl.tuner.inference import tuner_record

log = logging.getLogger(__name__)

NAME = "ddqn"
INPUTS = ("vae", "mdnrnn", "baselines")  # baselines optional: the learning curve's lines
# Keys of the ddqn section that configure the stage around the algorithm (DDQNConfig binds the rest).
STAGE_KEYS = ("num_envs", "logger", "report", "curve", "num_threads", "follow_load")


@dataclass(frozen=True)
class ReportConfig:
    """``ddqn.report``: the greedy tuner against a fixed baseline on paired routes."""

    episodes: int  # routes (0: no report)
    seed: int  # route / crowd seed
    baseline: str  # the params option of the fixed set(s) to compare with


@dataclass(frozen=True)
class DDQNStageConfig:
    """The ``ddqn`` section (``conf/stage/ddqn.yaml``): the algorithm and the stage around it."""

    algo: DDQNConfig
    num_envs: int  # parallel NavEnvs of the collector
    logger: str | None  # TorchRL logger (LOGGERS; None or "": none)
    report: ReportConfig
    curve: CurveConfig
    num_threads: int  # torch intra-op threads (with follow_load: at most)
    follow_load: bool  # fewer threads while other processes keep cores busy (ptdrl/threads.py)

    def __post_init__(self) -> None:
        if self.num_threads < 1:
            raise ValueError(f"config 'ddqn.num_threads': must be >= 1, got {self.num_threads}")
        check_logger(self.logger, f"{NAME}.logger")
        if self.num_envs < 1 or self.report.episodes < 0:
            raise ValueError(
                f"config 'ddqn': need num_envs >= 1 and report.episodes >= 0; "
                f"got {self.num_envs}, {self.report.episodes}"
            )


def check(cfg: Mapping[str, Any]) -> DDQNStageConfig:
    """The bound ``ddqn`` section (errors name the key), before anything runs."""
    sets = check_nav_config(cfg)
    if len(sets) < 2:
        raise ValueError(
            f"config 'params': the tuner chooses among its sets, and {sets.source} gives "
            f"{len(sets)} ({list(sets.names)}): give at least 2"
        )
    bind(TunerConfig, cfg["tuner"], "tuner")
    section = cfg[NAME]
    algo = DDQNConfig.from_mapping({k: v for k, v in section.items() if k not in STAGE_KEYS})
    stage = bind(
        DDQNStageConfig, {k: section[k] for k in STAGE_KEYS if k in section} | {"algo": algo}, NAME
    )
    parameter_sets_from_config(stage.report.baseline)  # the report's baseline exists
    return stage


def readable_checkpoint(path: Path) -> bool:
    """Whether ``path`` is a checkpoint to resume from. An unreadable one (a disk that filled,
    a file damaged since) is moved aside to ``<name>.unreadable`` with a warning, and the stage
    starts over: it could not resume from it, and would otherwise stop at it on every rerun."""
    if not path.is_file():
        return False
    try:
        read_ddqn_checkpoint(path)
    except (CheckpointError, ValueError) as err:
        aside = path.with_name(f"{path.name}.unreadable")
        path.replace(aside)
        log.warning(f"[ddqn] {err}: moved to {aside}; training starts over")
        return False
    return True


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Train (or resume, when ``out_dir`` holds a checkpoint) and report; returns the summary
    figures (frames, updates, episodes, frames/s, the greedy report)."""
    c = check(cfg)
    algo = c.algo
    use_threads(c.num_threads, c.follow_load, NAME)
    out = Path(out_dir)
    frames = (algo.total_frames, algo.steps_per_batch)
    setup = tuner_setup(cfg, inputs, c.num_envs, algo.compile, c.curve, frames)
    world_model = setup.world_model
    trainer = DDQNTrainer(
        setup.make_env,
        algo,
        out,
        logger=c.logger or "",
        progress=bool(cfg["progress"]),
        device=cfg["env"]["device"],
        tuner=tuner_record(cfg, world_model.state, world_model.encoder_bf16),
        greedy_eval=setup.curve,
        eval_every=c.curve.every,
    )
    resume = readable_checkpoint(out / CHECKPOINT)
    if resume:
        log.info(f"[ddqn] resuming {out / CHECKPOINT}")
    summary = finish_training(cfg, trainer.train(resume=resume), setup, out, "DDQN")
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
            setup.occ,
            setup.fields,
            progress=bool(cfg["progress"]),
        )
        log.info(summary["report"])
    return summary
