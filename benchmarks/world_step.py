"""Throughput of the batched world: crowd, lidar and cost-map per step, for several batch sizes.

    python benchmarks/world_step.py [--batch 1 16 64 256] [--steps 60] [--threads 1] [--device cpu]
        [--rounds 1] [--compile]

Prints the median milliseconds per batched step of each component and the world-steps/s of
crowd + lidar + cost-map together (robot kinematics and collision checks included in "robot").
With ``--rounds R`` each batch size is timed R times (a fresh world each time, one after the
other): the columns are the medians over the rounds and the last one the range of world-steps/s
(this machine's speed drifts by tens of percent within minutes). ``--compile``: the world with
its robot and crowd motion ``torch.compile``d (``World(compile=True)``, NavEnv's default
``env.compile``); the warm-up steps compile.
"""

from __future__ import annotations

import statistics
import time

import torch
from common import batch_sweep_parser, sweep_setup, sync

from ptdrl.config import bind
from ptdrl.envs.navstack.costmap import CostmapConfig, build_costmap
from ptdrl.envs.world.build import build_world


def timed(fn, device: torch.device) -> float:
    sync(device)
    t = time.perf_counter()
    fn()
    sync(device)
    return time.perf_counter() - t


def main() -> None:
    ap = batch_sweep_parser(__doc__, steps=60, config="world")
    ap.add_argument("--compile", action="store_true", help="torch.compile the motion")
    args = ap.parse_args()
    cfg, occ, fields, dev = sweep_setup(args, "world")
    cm_cfg = bind(CostmapConfig, cfg["costmap"], "costmap")
    print(
        f"map {occ.name} {occ.shape}, {cfg['crowd']['num_humans']} humans/env, "
        f"{cfg['lidar']['num_beams']} beams, threads {args.threads}, device {dev}, "
        f"compile {args.compile}"
    )
    print(
        f"{'B':>5} {'robot ms':>9} {'crowd ms':>9} {'lidar ms':>9} {'costmap ms':>11} "
        f"{'total ms':>9} {'world-steps/s':>14}" + (f" {'range':>13}" if args.rounds > 1 else "")
    )
    for b in args.batch:
        rounds = [
            bench_batch(cfg, occ, fields, cm_cfg, b, args.steps, dev, args.compile)
            for _ in range(args.rounds)
        ]
        med = {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}
        rates = [b / sum(r.values()) * 1e3 for r in rounds]
        spread = f" {min(rates):>6.0f}-{max(rates):<6.0f}" if args.rounds > 1 else ""
        print(
            f"{b:>5} {med['robot']:>9.2f} {med['crowd']:>9.2f} {med['lidar']:>9.2f} "
            f"{med['costmap']:>11.2f} {sum(med.values()):>9.2f} "
            f"{statistics.median(rates):>14.0f}{spread}"
        )


def bench_batch(
    cfg, occ, fields, cm_cfg, b: int, steps: int, dev: torch.device, compile: bool = False
) -> dict[str, float]:
    """Median ms per batched step of each piece of ``World.step`` plus the cost-map."""
    world = build_world(
        cfg["map"],
        cfg["crowd"],
        cfg["robot"],
        cfg["lidar"],
        b,
        0,
        dev,
        occ_map=occ,
        fields=fields,
        compile=compile,
    )
    radius = torch.full((b,), float(cfg["inflation_radius"]), device=dev)
    cmd_v = torch.full((b,), 0.4, device=dev)
    cmd_w = torch.full((b,), 0.2, device=dev)
    dt = 0.1
    r = world.robot

    def crowd() -> None:
        world.crowd_model.step(
            world.crowd, dt, r.pos, r.velocity_xy, world.robot_cfg.radius, world.generator
        )

    def costmap() -> None:
        build_costmap(
            r.pos,
            r.heading,
            world.ranges,
            world.beam_angles,
            world.lidar_cfg.max_range,
            radius,
            cm_cfg,
        )

    parts: dict[str, list[float]] = {"robot": [], "crowd": [], "lidar": [], "costmap": []}
    for k in range(steps + 5):
        times = (
            timed(lambda: world.step_robot(cmd_v, cmd_w, dt), dev),
            timed(crowd, dev),
            timed(world.update_scan, dev),
            timed(costmap, dev),
        )
        if k >= 5:  # warm-up
            for name, t in zip(parts, times, strict=True):
                parts[name].append(t)
        if k % 20 == 19:
            world.reset(world.collided)
    return {k: statistics.median(v) * 1e3 for k, v in parts.items()}


if __name__ == "__main__":
    main()
