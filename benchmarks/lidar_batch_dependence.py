"""Does an env's scan depend on the other envs of its batch? (A check, not a timing.)

    python benchmarks/lidar_batch_dependence.py [--batch 70] [--copies 7] [--steps 40]
        [hydra overrides of conf/nav.yaml, e.g. env.compile=false]

Drives a NavEnv of ``--batch`` envs under random switching. At every step it casts the scan of
those envs twice, without noise: on their own, and as the first ``--batch`` of ``--batch *
--copies`` envs whose other robots stand at the poses of shuffled envs of the batch (as in
a replicated world, whose copies are driven by other methods). Prints how many ranges differ and
by how much. The wall casts' exact traversal sizes its chunks by the number of rays still in
flight (``ptdrl.envs.world.lidar._LAST_CHUNK_BUDGET``), so a ray's last bits can depend on the
others'. A replicated evaluation's records are equal only where the cost-map's cells absorb
these differences.
"""

from __future__ import annotations

import argparse

import torch

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.lidar import scan


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--batch", type=int, default=70)
    ap.add_argument("--copies", type=int, default=7)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = compose_config("nav", args.overrides)
    b = args.batch
    env = make_nav_env(cfg, batch_size=b, seed=args.seed)
    world, gen = env.world, torch.Generator().manual_seed(args.seed)
    lidar = world.lidar_cfg.__class__(**{**vars(world.lidar_cfg), "noise_std": 0.0})
    td = env.reset()
    differ, total, largest = 0, 0, 0.0
    for _ in range(args.steps):
        td["action"] = torch.randint(0, len(env.param_sets), (b,), generator=gen)
        td = env.step(td)["next"]
        pos, heading, crowd = world.robot.pos, world.robot.heading, world.crowd
        others = [torch.randperm(b, generator=gen) for _ in range(args.copies - 1)]
        rows = torch.cat([torch.arange(b), *others])
        alone, _ = scan(
            lidar, world.map, pos, heading, crowd.pos, crowd.radius, None, True, world.compile
        )
        among, _ = scan(
            lidar,
            world.map,
            pos[rows],
            heading[rows],
            crowd.pos[rows],
            crowd.radius[rows],
            None,
            True,
            world.compile,
        )
        gap = (alone - among[:b]).abs()
        differ += int((gap > 0).sum())
        total += gap.numel()
        largest = max(largest, float(gap.max()))
    print(
        f"B = {b} alone against the same envs among {b * args.copies} "
        f"(compiled: {world.compile}, {args.steps} steps): {differ} of {total} ranges differ, "
        f"by at most {largest:.3g} m"
    )


if __name__ == "__main__":
    main()
