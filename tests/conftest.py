"""Shared fixtures: the project's default configs (composed from conf/ with Hydra) and maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from ptdrl.config import compose_config as compose_project_config
from ptdrl.envs.world.maps import OccupancyMap

__all__ = ["compose_config"]

# The simulator's tensors are small: one intra-op thread avoids waiting on a busy second core.
torch.set_num_threads(1)


def compose_config(name: str = "nav", overrides: list[str] | None = None) -> dict:
    """The project's config, with the simulator eager (``env.compile=false``) unless the test
    asks otherwise: compiling costs seconds per batch shape, and the compiled motion is checked
    against the eager one in test_crowd / test_world."""
    overrides = list(overrides or [])
    cfg = compose_project_config(name, overrides)
    if "compile" in cfg.get("env", {}) and not any(o.startswith("env.compile=") for o in overrides):
        cfg = compose_project_config(name, [*overrides, "env.compile=false"])
    return cfg


REPO = Path(__file__).resolve().parents[1]
SHARED_MAPS = REPO.parent / "shared" / "maps"


@pytest.fixture(scope="session")
def world_cfg() -> dict:
    return compose_config("world")


def box_map(
    width_m: float, height_m: float, resolution: float = 0.05, places: dict | None = None
) -> tuple[np.ndarray, OccupancyMap]:
    """An empty rectangular room with one-cell outer walls; returns (grid, map)."""
    h, w = round(height_m / resolution), round(width_m / resolution)
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ, OccupancyMap.from_occupancy(occ, resolution, (0.0, 0.0), "box", places)


def corridor_map(
    width: float = 2.0, length: float = 14.0, resolution: float = 0.05
) -> OccupancyMap:
    """A straight corridor along x with 2-cell walls and places 'west' and 'east' at its ends."""
    h, w = round((width + 0.2) / resolution), round(length / resolution)
    occ = np.zeros((h, w), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    mid = (h * resolution) / 2
    places = {"west": (0.8, mid), "east": (length - 0.8, mid)}
    return OccupancyMap.from_occupancy(occ, resolution, (0.0, 0.0), "corridor", places)
