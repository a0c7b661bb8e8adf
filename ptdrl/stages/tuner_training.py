"""What the two tuner stages (ddqn, applr) share around their trainer: the map, the frozen world
model and the training env on it, the greedy learning curve on held-out routes, and after the run
the pictures and the summary figures. Not a stage itself."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from torchrl.envs import EnvBase

from ptdrl.envs.world.build import load_map, load_map_pool, plan_fields
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.pool import pool_maps_driven
from ptdrl.evaluation.protocol import MethodSpec
from ptdrl.evaluation.report import GreedyCurve
from ptdrl.io import atomic_write_json
from ptdrl.modules.world_model import WorldModelTransform
from ptdrl.params import ParamRanges, inline_parameter_config
from ptdrl.policies.learned import CHECKPOINT
from ptdrl.stages import artifact
from ptdrl.stages.baselines import RESULT as BASELINES
from ptdrl.stages.baselines import load_baselines
from ptdrl.training.mdnrnn import CHECKPOINT as MDNRNN_CHECKPOINT
from ptdrl.training.off_policy import TrainResult
from ptdrl.training.plots import plot_greedy_curve, plot_learning_curve
from ptdrl.training.vae import CHECKPOINT as VAE_CHECKPOINT
from ptdrl.tuner.env import load_env_world_model, make_tuner_env

log = logging.getLogger(__name__)

# Observations the training loop never reads (the state holds what the tuner sees).
UNUSED_IN_TRAINING = ("costmap", "scan")


@dataclass(frozen=True)
class CurveConfig:
    """``<stage>.curve``: the greedy tuner on fixed held-out routes during training."""

    every: int  # frames between evaluations (0: none); also one at the end
    episodes: int  # routes
    seed: int  # their seed: neither training's nor the report's nor the evaluation's

    def __post_init__(self) -> None:
        if self.every < 0 or self.episodes < 1:
            raise ValueError(
                f"need every >= 0 and episodes >= 1, got {self.every}, {self.episodes}"
            )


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


@dataclass
class TunerSetup:
    """The training env factory ``make_env(seed)`` and what the stage reads beside it."""

    occ: OccupancyMap
    fields: GoalFields
    world_model: WorldModelTransform
    make_env: Callable[[int], EnvBase]
    curve: GreedyCurve | None


def tuner_setup(
    cfg: Mapping[str, Any],
    inputs: Mapping[str, Path],
    num_envs: int,
    compile_encoder: bool,
    curve: CurveConfig,
    frames: tuple[int, int],
    param_ranges: ParamRanges | None = None,
) -> TunerSetup:
    """The map and its goal fields, the world model of the ``vae`` / ``mdnrnn`` inputs, the
    training env (``num_envs`` NavEnvs + the world model; continuous actions with
    ``param_ranges``; the run's ``tuner.decision_period``) and the greedy curve (``None`` when
    ``curve.every`` is 0). ``frames``: the run's ``(total_frames, steps_per_batch)``; with a
    ``map.pool``, only the pool maps such a run drives are built."""
    occ = load_map(cfg["map"])  # (the greedy curve's map: the map group's, also with a pool)
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    # map.pool: the training maps
    period = int(cfg["tuner"]["decision_period"])
    total, per_batch = frames  # (the env steps of the collector's batches, in control steps)
    batch_steps = math.ceil(total / (num_envs * per_batch)) * per_batch * period
    max_maps = pool_maps_driven(cfg["map"], batch_steps)
    pool = load_map_pool(cfg["map"], cfg["robot"]["radius"], bool(cfg["progress"]), max_maps)
    world_model = load_env_world_model(
        cfg,
        artifact(inputs, "vae", VAE_CHECKPOINT),
        artifact(inputs, "mdnrnn", MDNRNN_CHECKPOINT),
        compile_encoder,
    )

    def make_env(seed: int) -> EnvBase:
        return make_tuner_env(
            cfg,
            world_model,
            num_envs,
            seed,
            None if pool else occ,
            None if pool else fields,
            drop_keys=UNUSED_IN_TRAINING,
            param_ranges=param_ranges,
            decision_period=period,
            pool=pool,
        )

    probe = None
    if curve.every > 0:
        probe = GreedyCurve(
            cfg,
            world_model,
            curve.episodes,
            curve.seed,
            occ,
            fields,
            curve_baselines(cfg, inputs),
            inline_parameter_config(["all"]),
            param_ranges=param_ranges,
        )
    return TunerSetup(occ, fields, world_model, make_env, probe)


def finish_training(
    cfg: Mapping[str, Any], result: TrainResult, setup: TunerSetup, out: Path, title: str
) -> dict[str, Any]:
    """After the run: ``learning_curve.png``, the greedy curve with its lines
    (``greedy_lines.json``, ``greedy_curve.png``), and the summary figures (frames, updates,
    episodes, wall-clock, frames/s, the checkpoint), logged."""
    plot_learning_curve(result.episodes, result.history, out / "learning_curve.png", title=title)
    if setup.curve is not None and result.greedy:
        lines = setup.curve.lines()
        atomic_write_json(out / "greedy_lines.json", lines, indent=1)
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
        f"{title}: {summary['frames']} frames, {summary['updates']} updates, "
        f"{summary['episodes']} episodes, {summary['mean_fps']:.0f} frames/s "
        f"(median batch {summary['median_fps']:.0f})"
    )
    return summary
