"""Build a map and a world from plain config mappings (what the Hydra entry points pass in)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from ptdrl.config import bind
from ptdrl.envs.world.crowd import CrowdConfig
from ptdrl.envs.world.geodesic import GoalFields, build_goal_fields
from ptdrl.envs.world.hospital import generate_hospital
from ptdrl.envs.world.lidar import LidarConfig
from ptdrl.envs.world.maps import MapError, OccupancyMap, pad_free
from ptdrl.envs.world.pool import pool_is_spread, pool_map_configs
from ptdrl.envs.world.robot import RobotConfig
from ptdrl.envs.world.ros_map import load_ros_map
from ptdrl.envs.world.routes import FixedRoutes, load_routes, routes_file
from ptdrl.envs.world.spread import compose_maps
from ptdrl.envs.world.world import RouteConfig, World

MAP_KINDS = ("procedural_hospital", "ros")
SEMANTICS = ("occupied", "free")  # map.unknown_is, map.outside_is


@dataclass(frozen=True)
class MapConfig:
    """The ``map`` group (``conf/map/``): what :func:`load_map` and :func:`plan_fields` read."""

    kind: str  # MAP_KINDS
    seed: int  # layout seed (procedural) and goal-place sampling
    resolution: float  # m / cell of the simulation grid
    path: str | None  # map_server YAML (kind ros)
    planning_resolution: float  # m / cell of the geodesic fields
    num_goals: int
    lookahead_steps: int
    route_min_length: float  # m
    planning_clearance: float | None  # m (None: the robot radius)
    start_clearance: float  # m
    wall_cost_distance: float  # m
    wall_cost_weight: float
    hospital: dict  # generate_hospital()'s layout knobs
    unknown_is: str  # SEMANTICS: what unknown map pixels are (ROS maps)
    outside_is: str  # SEMANTICS: what the space past the map's edge is
    outside_margin: float  # m of free ground around the map when outside_is is free
    routes: str | None  # fixed routes: null (sampled), "auto" (the map's sidecar) or a file
    pool: dict | None  # maps to train on in turn (ptdrl.envs.world.pool), null: this map only
    places: dict | None  # more named goal places {name: [x, y]} (m, map frame), null: none

    def __post_init__(self) -> None:
        if self.kind not in MAP_KINDS:
            raise MapError(
                f"config 'map': field 'kind' must be one of {MAP_KINDS}, got {self.kind!r}"
            )
        if self.kind == "ros" and (not self.path or self.path == "???"):  # (Hydra's missing)
            raise MapError("config 'map': kind 'ros' needs the field 'path' (a map_server YAML)")
        for name in ("unknown_is", "outside_is"):
            if getattr(self, name) not in SEMANTICS:
                raise MapError(
                    f"config 'map': field '{name}' must be one of {SEMANTICS}, "
                    f"got {getattr(self, name)!r}"
                )
        if not (math.isfinite(self.outside_margin) and self.outside_margin > 0):
            raise MapError(
                f"config 'map': field 'outside_margin' must be > 0 m, got {self.outside_margin}"
            )
        if self.routes is not None and not self.routes:
            raise MapError(
                "config 'map': field 'routes' must be null, 'auto' or a routes file, got ''"
            )
        for name, xy in (self.places or {}).items():
            ok = isinstance(xy, list | tuple) and len(xy) == 2
            if not (ok and all(isinstance(v, int | float) and math.isfinite(v) for v in xy)):
                raise MapError(
                    f"config 'map': field 'places' entry {name!r} must be [x, y] in m, got {xy!r}"
                )
        if not (self.resolution > 0 and self.planning_resolution > 0):
            raise MapError(
                f"config 'map': resolution and planning_resolution must be > 0, got "
                f"{self.resolution}, {self.planning_resolution}"
            )
        if self.num_goals < 2:
            raise MapError(
                f"config 'map': field 'num_goals' must be >= 2 goal places (routes and people go "
                f"from one to another), got {self.num_goals}"
            )


PACKAGE_MAPS = Path(__file__).resolve().parents[2] / "maps"  # ptdrl/maps/: the shipped maps
PACKAGE_SCHEME = "pkg://"


def map_path(path: str) -> Path:
    """A map path of the config: ``pkg://<folder>/map.yaml`` is a map shipped in ``ptdrl/maps/``;
    anything else is a file path."""
    if path.startswith(PACKAGE_SCHEME):
        return PACKAGE_MAPS / path[len(PACKAGE_SCHEME) :]
    return Path(path)


def bind_map_config(map_cfg: Mapping[str, Any]) -> MapConfig:
    """The bound ``map`` group; ``routes``, ``pool`` and ``places`` may be absent (null: sampled
    routes, one map, no places of the config), as in the configs that stage folders of older runs
    recorded."""
    return bind(MapConfig, {"routes": None, "pool": None, "places": None, **map_cfg}, "map")


@dataclass(frozen=True)
class PoolMap:
    """One map of ``map.pool``: its map group, the map and its goal fields."""

    map_cfg: dict
    occ_map: OccupancyMap
    fields: GoalFields


def check_map_pool(map_cfg: Mapping[str, Any]) -> list[dict]:
    """The map groups of ``map.pool`` ([] without one), each bound and its routes file read:
    what a stage checks at launch (``MapError`` naming the pool map otherwise)."""
    return check_map_configs(pool_map_configs(map_cfg), "config 'map.pool'")


def check_map_configs(configs: list[dict], where: str) -> list[dict]:
    """``configs`` (map groups of a list, e.g. ``map.pool``'s), each bound and its routes file
    read (a ``MapError`` that names ``where`` and the map otherwise)."""
    for i, cfg in enumerate(configs):
        try:
            bind_map_config(cfg)
            load_map_routes(cfg)
        except (MapError, TypeError, ValueError) as err:
            raise MapError(f"{where}: map {i} ({cfg.get('path') or cfg}): {err}") from err
    return configs


def load_map_pool(
    map_cfg: Mapping[str, Any],
    robot_radius: float,
    progress: bool = True,
    max_maps: int | None = None,
) -> list[PoolMap]:
    """Every map of ``map.pool`` with its goal fields, in rotation order ([] without a pool), or
    its first ``max_maps`` (those a run drives, :func:`~ptdrl.envs.world.pool.pool_maps_driven`;
    the env refuses to rotate past them); a progress bar over the maps with ``progress``. With
    ``every: spread``, one map that lays them all side by side
    (:func:`~ptdrl.envs.world.spread.compose_maps`; its map group: the group without its pool)."""
    configs = check_map_pool(map_cfg)[:max_maps]
    out = []
    for cfg in tqdm(configs, desc="map pool", unit="map", disable=not progress or len(configs) < 2):
        occ = load_map(cfg)
        out.append(PoolMap(cfg, occ, plan_fields(occ, cfg, robot_radius)))
    if out and pool_is_spread(map_cfg):  # one composite map (the maps' own fields freed)
        occ, fields = compose_maps([(p.occ_map, p.fields) for p in out])
        out = [PoolMap({k: v for k, v in map_cfg.items() if k != "pool"}, occ, fields)]
    return out


def load_map_routes(map_cfg: Mapping[str, Any]) -> FixedRoutes | None:
    """The fixed routes of ``map.routes`` (``null``/absent: ``None``, routes are sampled;
    ``auto``: ``<map stem>.json`` beside a ROS map's YAML if there is one; else a routes file,
    :mod:`ptdrl.envs.world.routes`), read and checked field by field; their geometry (free,
    reachable) is checked by :class:`World`."""
    value, path = map_cfg.get("routes"), map_cfg.get("path")  # (the keys it reads, unbound)
    map_file = map_path(str(path)) if map_cfg.get("kind") == "ros" and path else None
    if isinstance(value, str) and value.startswith(PACKAGE_SCHEME):
        value = str(map_path(value))
    file = routes_file(value, map_file)
    return None if file is None else load_routes(file)


def load_map(map_cfg: Mapping[str, Any]) -> OccupancyMap:
    """The map described by a ``conf/map`` entry: a procedural hospital or a ROS map file, with
    ``unknown_is`` (ROS maps) and ``outside_is`` (a free ring ``outside_margin`` m wide when
    free) applied, and the config's ``places`` added to the map's own."""
    c = bind_map_config(map_cfg)
    if c.kind == "procedural_hospital":
        occ = generate_hospital(seed=c.seed, resolution=c.resolution, **dict(c.hospital or {}))
    else:
        occ = load_ros_map(
            map_path(str(c.path)),
            resolution=c.resolution,
            unknown_occupied=c.unknown_is == "occupied",
            outside_occupied=c.outside_is == "occupied",
        )
    occ = pad_free(occ, c.outside_margin) if c.outside_is == "free" else occ
    if c.places:
        extra = {str(k): (float(x), float(y)) for k, (x, y) in c.places.items()}
        occ = dataclasses.replace(occ, places={**occ.places, **extra})
    return occ


def planning_clearance(map_cfg: Mapping[str, Any], robot: RobotConfig | float) -> float:
    """Clearance (m) of global paths from walls: ``map.planning_clearance``, at least the robot
    radius (null: the radius). ``robot``: its config or its radius (m)."""
    radius = float(robot.radius if isinstance(robot, RobotConfig) else robot)
    value = map_cfg.get("planning_clearance")
    return radius if value is None else max(float(value), radius)


def plan_fields(
    occ_map: OccupancyMap, map_cfg: Mapping[str, Any], robot_radius: float
) -> GoalFields:
    """Geodesic fields for the map's routes, keeping :func:`planning_clearance` (m) from walls:
    ``map.planning_clearance``, at least ``robot_radius`` (m); with fixed routes
    (``map.routes``), their goals come first (:func:`load_map_routes`), then the map's places
    (those of ``map.places`` must all become goal places: ``MapError`` otherwise)."""
    routes = load_map_routes(map_cfg)
    clearance, cell = (
        planning_clearance(map_cfg, robot_radius),
        float(map_cfg["planning_resolution"]),
    )
    if cell > clearance:  # (a path's clearance is measured at cell centres)
        raise MapError(
            f"config 'map': field 'planning_resolution' {cell:g} m is coarser than the paths' "
            f"clearance from walls ({clearance:g} m: map.planning_clearance, at least "
            f"robot.radius): the planning grid cannot keep it"
        )
    fields = build_goal_fields(
        occ_map,
        clearance=clearance,
        resolution=cell,
        num_goals=int(map_cfg["num_goals"]),
        lookahead_steps=int(map_cfg["lookahead_steps"]),
        seed=int(map_cfg.get("seed", 0)),
        wall_cost_distance=float(map_cfg["wall_cost_distance"]),
        wall_cost_weight=float(map_cfg["wall_cost_weight"]),
        start_clearance=float(map_cfg["start_clearance"]),
        fixed_goals=None if routes is None else routes.goal,
        fixed_goals_source="" if routes is None else routes.source,
    )
    # A place of the config that build_goal_fields left out (no roomy free cell of the largest
    # component within 0.5 m, or the cell of another goal) is an error, not a silent omission.
    missing = [name for name in (map_cfg.get("places") or {}) if name not in fields.goal_names]
    if missing:
        raise MapError(
            f"{occ_map.name}: config 'map': field 'places' {missing} are not goal places: each "
            f"needs a free cell of the connected free space within 0.5 m, at least "
            f"map.start_clearance ({map_cfg['start_clearance']} m) from walls, that no other "
            f"goal place (or route goal) takes"
        )
    return fields


def build_world(
    map_cfg: Mapping[str, Any],
    crowd_cfg: Mapping[str, Any],
    robot_cfg: Mapping[str, Any],
    lidar_cfg: Mapping[str, Any],
    batch_size: int,
    seed: int = 0,
    device: torch.device | str = "cpu",
    occ_map: OccupancyMap | None = None,
    fields: GoalFields | None = None,
    compile: bool = False,
    replicas: int = 1,
) -> World:
    """A :class:`World` of ``batch_size`` envs from config mappings (map and fields may be
    passed in to share them between worlds, planned with :func:`plan_fields` from the same
    ``map_cfg``; ``compile``: see :class:`World`). With ``map.routes``, the envs drive the
    map's fixed routes (env ``i`` route ``i mod R``) instead of sampled ones. ``replicas``: the
    batch is that many copies of one batch (:class:`World`)."""
    robot = bind(RobotConfig, robot_cfg, "robot")
    fixed_routes = load_map_routes(map_cfg)  # (a bad routes file fails before the map is read)
    occ_map = occ_map if occ_map is not None else load_map(map_cfg)
    fields = fields if fields is not None else plan_fields(occ_map, map_cfg, robot.radius)
    return World(
        occ_map,
        fields,
        crowd=bind(CrowdConfig, crowd_cfg, "crowd"),
        robot=robot,
        lidar=bind(LidarConfig, lidar_cfg, "lidar"),
        routes=RouteConfig(min_length=float(map_cfg["route_min_length"])),
        fixed_routes=fixed_routes,
        batch_size=batch_size,
        seed=seed,
        device=device,
        compile=compile,
        replicas=replicas,
    )
