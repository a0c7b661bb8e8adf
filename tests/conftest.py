"""Shared fixtures: the project's default configs (composed from conf/ with Hydra), maps and a tiny
real collection."""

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


# The tiny real collection of collected_dataset: 16 envs x 10 control steps in the small house
# (cheap to plan) with 4 humans, episodes cut at 10 steps: 16 episodes, 160 rows.
COLLECTED = {"envs": 16, "steps": 10, "max_steps": 10}


@pytest.fixture(scope="session")
def collected_dataset(tmp_path_factory) -> Path:
    """A world-model dataset written by the real collector
    (:func:`ptdrl.collectors.dataset.collect_dataset`, random parameter switching), as the
    collect stage writes it (see ``COLLECTED``); tests read it, never write to it."""
    from ptdrl.collectors.dataset import collect_dataset
    from ptdrl.envs.factory import make_nav_env
    from ptdrl.policies.random_switch import RandomSwitchPolicy

    cfg = compose_config(
        "nav",
        [
            "map=aws_small_house",
            f"map.path={SHARED_MAPS / 'aws_small_house' / 'map.yaml'}",
            "map.num_goals=8",
            "crowd.num_humans=4",
            f"env.episode.max_steps={COLLECTED['max_steps']}",
        ],
    )
    b = COLLECTED["envs"]
    path = tmp_path_factory.mktemp("collected") / "dataset"
    threads = torch.get_num_threads()
    collect_dataset(
        lambda seed: make_nav_env(cfg, batch_size=b, seed=seed),
        lambda env, seed: RandomSwitchPolicy(len(env.param_sets), b, seed=seed),
        path,
        total_frames=b * COLLECTED["steps"],
        frames_per_batch=b * COLLECTED["steps"],
        progress=False,
    )
    # The DWA's CPU wavefront (numba, OpenMP threading layer) leaves torch with 2 intra-op
    # threads: on a busy machine the tests that train after it would run several times slower.
    torch.set_num_threads(threads)
    return path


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
