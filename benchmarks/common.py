"""What the throughput benchmarks share: the command line of a batch-size sweep, the map and
config it sweeps, and a device sync before reading the clock."""

from __future__ import annotations

import argparse

import torch

from ptdrl.config import compose_config
from ptdrl.envs.world.build import load_map, load_map_pool, plan_fields
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.pool import pool_is_spread


def sync(device: torch.device) -> None:
    """Wait for the device's queued work (CUDA kernels run asynchronously)."""
    if device.type == "cuda":
        torch.cuda.synchronize()


def batch_sweep_parser(doc: str | None, steps: int, config: str) -> argparse.ArgumentParser:
    """``--batch B...``, ``--steps``, ``--threads``, ``--device``, ``--rounds`` and Hydra
    ``overrides`` of ``conf/<config>.yaml``; a script adds its own options."""
    ap = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 16, 64, 256])
    ap.add_argument("--steps", type=int, default=steps, help="timed steps per batch size")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--rounds", type=int, default=1, help="timings per batch size (medians)")
    ap.add_argument("overrides", nargs="*", help=f"Hydra overrides of conf/{config}.yaml")
    return ap


def sweep_setup(
    args: argparse.Namespace, config: str
) -> tuple[dict, OccupancyMap, GoalFields, torch.device]:
    """Apply ``--threads`` and compose ``conf/<config>.yaml`` with the overrides: the config, its
    map, the map's goal fields and the ``--device``. With ``map.pool.every=spread``, the map is
    the pool's composite map (every pool map at once, ptdrl/envs/world/spread.py)."""
    torch.set_num_threads(args.threads)
    cfg = compose_config(config, args.overrides)
    if pool_is_spread(cfg["map"]):
        [whole] = load_map_pool(cfg["map"], cfg["robot"]["radius"])
        return cfg, whole.occ_map, whole.fields, torch.device(args.device)
    occ = load_map(cfg["map"])
    return cfg, occ, plan_fields(occ, cfg["map"], cfg["robot"]["radius"]), torch.device(args.device)
