"""Build a :class:`NavEnv` from plain config mappings (``conf/nav.yaml``'s groups)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from ptdrl.config import bind
from ptdrl.devices import resolve_device
from ptdrl.envs.contexts import ContextConfig
from ptdrl.envs.nav_env import EpisodeConfig, NavEnv, check_sets_translate
from ptdrl.envs.navstack.costmap import CostmapConfig
from ptdrl.envs.navstack.dwa import DWAConfig
from ptdrl.envs.navstack.safety import SafetyConfig
from ptdrl.envs.processes import check_process
from ptdrl.envs.reward import RewardConfig
from ptdrl.envs.world.build import (
    PoolMap,
    bind_map_config,
    build_world,
    check_map_pool,
    load_map_routes,
)
from ptdrl.envs.world.crowd import CrowdConfig
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.lidar import LidarConfig
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.pool import pool_is_spread, pool_map_configs, pool_rotation_steps
from ptdrl.envs.world.robot import RobotConfig
from ptdrl.params import MAX_VEL_X, ParameterSets, ParamRanges, parameter_sets_from_config


def make_nav_env(
    cfg: Mapping[str, Any],
    batch_size: int | None = None,
    device: torch.device | str | None = None,
    seed: int | None = None,
    occ_map: OccupancyMap | None = None,
    fields: GoalFields | None = None,
    param_sets: ParameterSets | None = None,
    base_dir: str | Path = ".",
    param_ranges: ParamRanges | None = None,
    pool: Sequence[PoolMap] = (),
    replicas: int = 1,
) -> NavEnv:
    """A NavEnv from a resolved ``conf/nav.yaml`` mapping; arguments override ``cfg['env']``.
    ``param_ranges``: continuous parameters as the action (NavEnv). ``pool``: the maps of
    ``map.pool`` (:func:`~ptdrl.envs.world.build.load_map_pool`) to drive in turn, every
    ``map.pool.every`` batch steps, instead of the map group's own map (world ``i`` seeded
    ``seed + i``), or all at once with ``every: spread`` (the one composite map that
    ``load_map_pool`` gives, :mod:`ptdrl.envs.world.spread`). ``replicas``: the batch is that
    many copies of ``batch_size / replicas`` envs on the same routes and crowds, with the same
    random numbers (:class:`World`; for paired rollouts of several policies in one batch)."""
    check_process("make_nav_env")  # before any torch work: a forked child would hang in it
    env_cfg = cfg["env"]
    b = int(batch_size if batch_size is not None else env_cfg["batch_size"])
    seed = int(seed if seed is not None else env_cfg["seed"])
    if pool and (occ_map is not None or fields is not None):
        raise ValueError("make_nav_env: give either a map pool or occ_map / fields, not both")
    maps = [(p.map_cfg, p.occ_map, p.fields) for p in pool] or [(cfg["map"], occ_map, fields)]
    spread = bool(pool) and pool_is_spread(cfg["map"])  # (load_map_pool composed them: one map)
    worlds = [
        build_world(
            map_cfg,
            cfg["crowd"],
            cfg["robot"],
            cfg["lidar"],
            b,
            seed=seed + i,
            device=device if device is not None else env_cfg["device"],
            occ_map=occ,
            fields=planned,
            compile=bool(env_cfg["compile"]),
            replicas=replicas,
        )
        for i, (map_cfg, occ, planned) in enumerate(maps)
    ]
    sets = (
        param_sets
        if param_sets is not None
        else parameter_sets_from_config(cfg["params"], base_dir)
    )
    return NavEnv(
        worlds[0],
        sets,
        costmap=bind(CostmapConfig, cfg["costmap"], "costmap"),
        dwa=bind(DWAConfig, cfg["dwa"], "dwa"),
        episode=bind(EpisodeConfig, env_cfg["episode"], "env.episode"),
        reward=bind(RewardConfig, cfg["reward"], "reward"),
        contexts=bind(ContextConfig, env_cfg["contexts"], "env.contexts"),
        safety=bind(SafetyConfig, cfg["safety"], "safety"),
        param_ranges=param_ranges,
        pool=worlds[1:],
        rotate_every=pool_rotation_steps(cfg["map"]) if len(worlds) > 1 else 0,
        pool_total=len(pool_map_configs(cfg["map"], base_dir)) if pool and not spread else 0,
    )


def nav_sets_and_v_max(
    cfg: Mapping[str, Any], base_dir: str | Path = "."
) -> tuple[ParameterSets, float]:
    """The parameter sets and the reward's ``v_max`` (m/s) that :func:`make_nav_env` gives its
    NavEnv for ``cfg`` (no ``param_sets`` argument), without building a map or a world."""
    sets = parameter_sets_from_config(cfg["params"], base_dir)
    reward = bind(RewardConfig, cfg["reward"], "reward")
    return sets, reward.resolve_v_max(sets.table[:, MAX_VEL_X])


def check_nav_config(cfg: Mapping[str, Any], base_dir: str | Path = ".") -> ParameterSets:
    """Bind every NavEnv group of a resolved config (:func:`ptdrl.config.bind`: unknown,
    missing and mistyped keys are errors naming the group and key) and read its parameter sets,
    without building a map or a world (the fixed routes file of ``map.routes``, if any, is read
    and checked field by field): what a stage checks at launch. Returns the sets."""
    env_cfg = cfg["env"]
    bind_map_config(cfg["map"])
    load_map_routes(cfg["map"])
    check_map_pool(cfg["map"])
    sections = (
        (CrowdConfig, cfg["crowd"], "crowd"),
        (RobotConfig, cfg["robot"], "robot"),
        (LidarConfig, cfg["lidar"], "lidar"),
        (CostmapConfig, cfg["costmap"], "costmap"),
        (DWAConfig, cfg["dwa"], "dwa"),
        (SafetyConfig, cfg["safety"], "safety"),
        (EpisodeConfig, env_cfg["episode"], "env.episode"),
        (RewardConfig, cfg["reward"], "reward"),
        (ContextConfig, env_cfg["contexts"], "env.contexts"),
    )
    bound = {section: bind(cls, values, section) for cls, values, section in sections}
    resolve_device(env_cfg["device"], "env.device", auto=False)
    sets = parameter_sets_from_config(cfg["params"], base_dir)
    check_sets_translate(sets, bound["dwa"])
    return sets
