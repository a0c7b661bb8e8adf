"""Build a :class:`NavEnv` from plain config mappings (``conf/nav.yaml``'s groups)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from ptdrl.envs.contexts import ContextConfig
from ptdrl.envs.nav_env import EpisodeConfig, NavEnv, RewardConfig
from ptdrl.envs.navstack.costmap import CostmapConfig
from ptdrl.envs.navstack.dwa import DWAConfig
from ptdrl.envs.world.build import build_world, config_from_mapping
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.params import ParameterSets, parameter_sets_from_config


def make_nav_env(
    cfg: Mapping[str, Any],
    batch_size: int | None = None,
    device: torch.device | str | None = None,
    seed: int | None = None,
    occ_map: OccupancyMap | None = None,
    fields: GoalFields | None = None,
    param_sets: ParameterSets | None = None,
    base_dir: str | Path = ".",
) -> NavEnv:
    """A NavEnv from a resolved ``conf/nav.yaml`` mapping; arguments override ``cfg['env']``."""
    env_cfg = cfg["env"]
    b = int(batch_size if batch_size is not None else env_cfg["batch_size"])
    world = build_world(
        cfg["map"],
        cfg["crowd"],
        cfg["robot"],
        cfg["lidar"],
        b,
        seed=int(seed if seed is not None else env_cfg["seed"]),
        device=device if device is not None else env_cfg["device"],
        occ_map=occ_map,
        fields=fields,
        compile=bool(env_cfg["compile"]),
    )
    sets = (
        param_sets
        if param_sets is not None
        else parameter_sets_from_config(cfg["params"], base_dir)
    )
    return NavEnv(
        world,
        sets,
        costmap=config_from_mapping(CostmapConfig, cfg["costmap"], "costmap"),
        dwa=config_from_mapping(DWAConfig, cfg["dwa"], "dwa"),
        episode=config_from_mapping(EpisodeConfig, env_cfg["episode"], "env.episode"),
        reward=config_from_mapping(RewardConfig, cfg["reward"], "reward"),
        contexts=config_from_mapping(ContextConfig, env_cfg["contexts"], "env.contexts"),
    )
