"""Stage 4: train the DDQN parameter tuner on NavEnv + the frozen world model.

    python experiments/train_ddqn.py vae=RUN/vae.pt mdnrnn=RUN/mdnrnn.pt
    python experiments/train_ddqn.py vae=... mdnrnn=... ddqn.total_frames=20000 num_envs=16
    python experiments/train_ddqn.py vae=... mdnrnn=... hydra.run.dir=<killed run> resume=true

Options: ``conf/train_ddqn.yaml`` (stage) and ``conf/ddqn/default.yaml`` (the algorithm, see
:class:`ptdrl.training.ddqn.DDQNConfig`), plus every NavEnv group (map, crowd, params, reward...).
Writes to the run folder: ``checkpoint.pt`` (everything to resume; atomic), ``metrics.csv`` (one
row per collector batch), ``episodes.csv``, ``logs/`` (TorchRL logger), ``learning_curve.png``,
and ``report.md`` / ``report.json`` (the greedy tuner against the Default set on fixed routes).
:func:`run_ddqn` does the same without Hydra (the pipeline calls it).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from ptdrl.config import CONF_DIR
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.evaluation.report import greedy_report
from ptdrl.params import load_parameter_sets
from ptdrl.training.ddqn import CHECKPOINT, DDQNConfig, DDQNTrainer, load_q_actor
from ptdrl.training.plots import plot_learning_curve
from ptdrl.training.tuner_env import load_world_model, make_tuner_env


def run_ddqn(cfg: Mapping[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Train (or resume, ``cfg['resume']``) and report; ``cfg`` is the resolved
    ``conf/train_ddqn.yaml`` with absolute checkpoint paths. Returns the summary figures."""
    torch.set_num_threads(int(cfg["num_threads"]))
    out = Path(out_dir)
    algo = DDQNConfig.from_mapping(cfg["ddqn"])
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    world_model = load_world_model(cfg["vae"], cfg["mdnrnn"], cfg["env"]["device"])

    def make_env(seed: int):
        return make_tuner_env(cfg, world_model, int(cfg["num_envs"]), seed, occ, fields)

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


@hydra.main(version_base=None, config_path="../conf", config_name="train_ddqn")
def main(cfg: DictConfig) -> None:
    c = OmegaConf.to_container(cfg, resolve=True)
    c["vae"], c["mdnrnn"] = to_absolute_path(c["vae"]), to_absolute_path(c["mdnrnn"])
    if c["map"].get("path"):
        c["map"]["path"] = to_absolute_path(c["map"]["path"])
    run_ddqn(c, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    main()
