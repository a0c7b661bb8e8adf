"""The berth people alone give the robot, at each robot speed (the robot does not avoid anyone).

    python benchmarks/crowd_berth.py [--speeds 0 0.15 0.5 1.0 1.5] [--seeds 16] [--steps 800]
        [--width 3.0] [overrides of conf/world.yaml, e.g. crowd.robot_distance_scale=4]

A robot shuttles along the centre line of a straight corridor (30 m long, ``--width`` m wide) at a
fixed speed, turning at 4 m from either end (a robot at speed 0 stands in the middle); 20 people
(``crowd.num_humans``) walk between the two ends past it. Per step, after a 10 s warm-up, the
body-to-body gap to the nearest person; printed: its 1st, 5th and 25th percentiles over all steps
and crowds (m), and the fraction of steps closer than 0.3 m. It separates the crowd's share of the
gaps in the fixed-set table (``experiments/fixed_sets.py``, where the DWA also steers) from the
planner's: equal figures at every speed mean that people give a slow robot the berth they give a
fast one, and that any difference there comes from the robot's own avoidance.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from ptdrl.config import bind, compose_config
from ptdrl.envs.world.crowd import Crowd, CrowdConfig
from ptdrl.envs.world.geodesic import build_goal_fields
from ptdrl.envs.world.maps import OccupancyMap


def corridor(width: float, length: float, resolution: float = 0.05) -> OccupancyMap:
    """A straight corridor along x (walls 2 cells thick) with places at its two ends."""
    h, w = round((width + 0.2) / resolution), round(length / resolution)
    occ = np.zeros((h, w), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    mid = (h * resolution) / 2
    places = {"west": (0.8, mid), "east": (length - 0.8, mid)}
    return OccupancyMap.from_occupancy(occ, resolution, (0.0, 0.0), "corridor", places)


def nearest_gaps(
    cfg: dict, speed: float, width: float, seeds: int, steps: int, robot_radius: float
) -> torch.Tensor:
    """Gap (m) from the robot's body to the nearest person's, ``[(steps - 100) * seeds]``."""
    length = 30.0
    occ = corridor(width, length)
    fields = build_goal_fields(occ, clearance=0.2, num_goals=2)
    crowd = Crowd(bind(CrowdConfig, cfg["crowd"], "crowd"), occ, fields)
    mid = occ.size_m[1] / 2
    g = torch.Generator().manual_seed(7)
    robot = torch.tensor([[4.0 if speed > 0 else length / 2, mid]]).repeat(seeds, 1)
    state = crowd.sample(seeds, robot, g)
    heading = torch.ones(seeds)  # +1 east, -1 west
    out = []
    for t in range(steps):
        heading = torch.where(
            robot[:, 0] > length - 4, -1.0, torch.where(robot[:, 0] < 4.0, 1.0, heading)
        )
        vel = torch.stack([speed * heading, torch.zeros(seeds)], -1)
        robot = robot + 0.1 * vel
        crowd.step(state, 0.1, robot, vel, robot_radius, g)
        if t >= 100:
            gap = (state.pos - robot[:, None]).norm(dim=-1) - state.radius - robot_radius
            out.append(gap.min(1).values)
    return torch.cat(out)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.0, 0.15, 0.5, 1.0, 1.5])
    ap.add_argument("--seeds", type=int, default=16, help="crowds (batch size)")
    ap.add_argument("--steps", type=int, default=800, help="steps of 0.1 s per crowd")
    ap.add_argument("--width", type=float, default=3.0, help="corridor width (m)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of conf/world.yaml")
    args = ap.parse_args()
    if args.steps <= 100 or args.seeds < 1 or args.width <= 1.0:
        ap.error("need --steps > 100 (10 s of warm-up), --seeds >= 1 and --width > 1 m")
    torch.set_num_threads(1)
    cfg = compose_config("world", args.overrides)
    radius = float(cfg["robot"]["radius"])
    print(
        f"corridor {args.width} m x 30 m, {cfg['crowd']['num_humans']} people, {args.seeds} crowds"
    )
    print("speed (m/s) | p01 gap (m) | p05 gap (m) | p25 gap (m) | steps < 0.3 m")
    for speed in args.speeds:
        gaps = nearest_gaps(cfg, speed, args.width, args.seeds, args.steps, radius)
        q = torch.quantile(gaps, torch.tensor([0.01, 0.05, 0.25])).tolist()
        close = float((gaps < 0.3).float().mean())
        print(f"{speed:11.2f} | {q[0]:11.3f} | {q[1]:11.3f} | {q[2]:11.3f} | {close:13.3f}")


if __name__ == "__main__":
    main()
