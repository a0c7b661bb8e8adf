"""Stage 4 wired up: NavEnv + frozen world model -> :class:`DDQNTrainer` -> learning curve and
the greedy report (``experiments/train_ddqn.py`` and the pipeline call :func:`run_ddqn`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from ptdrl.config import CONF_DIR
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.evaluation.report import greedy_report
from ptdrl.params import load_parameter_sets
from ptdrl.training.ddqn import CHECKPOINT, DDQNConfig, DDQNTrainer, load_q_actor
from ptdrl.training.plots import plot_learning_curve
from ptdrl.training.tuner_env import load_env_world_model, make_tuner_env

# Observations the DDQN loop never reads (the state holds what the tuner sees).
UNUSED_IN_TRAINING = ("costmap", "scan")


def run_ddqn(cfg: Mapping[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Train (or resume, ``cfg['resume']``) and report; ``cfg`` is the resolved
    ``conf/train_ddqn.yaml`` with absolute checkpoint paths. Returns the summary figures."""
    torch.set_num_threads(int(cfg["num_threads"]))
    out = Path(out_dir)
    algo = DDQNConfig.from_mapping(cfg["ddqn"])
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    world_model = load_env_world_model(cfg, cfg["vae"], cfg["mdnrnn"], algo.compile)

    def make_env(seed: int):
        return make_tuner_env(
            cfg, world_model, int(cfg["num_envs"]), seed, occ, fields, drop_keys=UNUSED_IN_TRAINING
        )

    trainer = DDQNTrainer(
        make_env,
        algo,
        out,
        logger=str(cfg["logger"] or ""),
        progress=bool(cfg["progress"]),
        device=cfg["env"]["device"],
    )
    result = trainer.train(resume=bool(cfg["resume"]))
    plot_learning_curve(result.episodes, result.history, out / "learning_curve.png")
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
    print(
        f"DDQN: {summary['frames']} frames, {summary['updates']} updates, "
        f"{summary['episodes']} episodes, {summary['mean_fps']:.0f} frames/s "
        f"(median batch {summary['median_fps']:.0f})"
    )
    episodes = int(cfg["report"]["episodes"])
    if episodes > 0:
        actor = load_q_actor(out / CHECKPOINT, cfg["env"]["device"])
        baseline = load_parameter_sets(CONF_DIR / "params" / f"{cfg['report']['baseline']}.yaml")
        summary["report"] = greedy_report(
            cfg,
            world_model,
            actor,
            baseline,
            out,
            episodes,
            int(cfg["report"]["seed"]),
            occ,
            fields,
            progress=bool(cfg["progress"]),
        )
        print(summary["report"])
    return summary
