"""Simulate a crowded world for a few seconds and write a PNG of it.

python experiments/render_world.py                       # procedural hospital, 20 humans
python experiments/render_world.py map=aws_hospital crowd.num_humans=40 output=aws.png
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from stage_main import absolute_paths
from tqdm import trange

from ptdrl.config import bind
from ptdrl.envs.navstack.costmap import CostmapConfig, build_costmap
from ptdrl.envs.navstack.global_planner import local_goal, plan_paths, update_progress
from ptdrl.envs.render import check_png_path, render_world, save_png
from ptdrl.envs.world.build import build_world


@hydra.main(version_base=None, config_path="../conf", config_name="world")
def main(cfg: DictConfig) -> None:
    c = absolute_paths(OmegaConf.to_container(cfg, resolve=True))
    out = Path(c["output"])
    if not out.is_absolute():  # relative to this run's Hydra output folder
        out = Path(HydraConfig.get().runtime.output_dir) / out
    check_png_path(out)  # fail before the simulation, not after
    if int(c["warmup_steps"]) < 0 or not float(c["inflation_radius"]) >= 0:
        raise ValueError(
            f"need warmup_steps >= 0 and inflation_radius >= 0 m, got {c['warmup_steps']} and "
            f"{c['inflation_radius']}"
        )
    world = build_world(
        c["map"], c["crowd"], c["robot"], c["lidar"], c["batch_size"], c["seed"], c["device"]
    )
    costmap_cfg = bind(CostmapConfig, c["costmap"], "costmap")
    plan = plan_paths(world.fields, world.goal, world.robot.pos)
    cmd_v = torch.full((world.batch_size,), float(c["command"][0]), device=world.device)
    cmd_w = torch.full((world.batch_size,), float(c["command"][1]), device=world.device)
    for _ in trange(int(c["warmup_steps"]), desc="simulating", leave=False):
        world.step(cmd_v, cmd_w, 0.1)
    plan.progress = update_progress(plan, world.robot.pos, horizon=50)
    radius = torch.full((world.batch_size,), float(c["inflation_radius"]), device=world.device)
    cmap = build_costmap(
        world.robot.pos,
        world.robot.heading,
        world.ranges,
        world.beam_angles,
        world.lidar_cfg.max_range,
        radius,
        costmap_cfg,
    )
    image = render_world(world, plan, cmap, local_goal(plan, cmap))
    out = save_png(image, out)
    print(f"wrote {out.resolve()}")


if __name__ == "__main__":
    main()
