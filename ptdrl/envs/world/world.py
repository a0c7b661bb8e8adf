"""The batched simulated world: one static map, and per environment a robot, a crowd and a lidar.

This is what Gazebo was in the paper. It knows nothing of the navigation stack: it takes a
velocity command and gives back the scan, the odometry and ground truth (collisions, humans).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import torch

from ptdrl.envs.world.crowd import Crowd, CrowdConfig, CrowdState
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.lidar import LidarConfig, scan
from ptdrl.envs.world.maps import MapError, OccupancyMap
from ptdrl.envs.world.replicas import replica_rows, tile
from ptdrl.envs.world.robot import (
    RobotConfig,
    RobotState,
    disk_hits_disks,
    disk_hits_map,
    integrate_unicycle,
    limit_command,
)
from ptdrl.envs.world.routes import FixedRoutes

log = logging.getLogger(__name__)

# Who moved at an episode's first contact (``World.collision_kind``, an index into this):
# the robot drove into a wall or into a person, or a person reached the robot's body (only when
# the crowd squeezes one against it: people never step into the robot, ``ptdrl.envs.world.crowd``)
# while the robot stood (speed below ``robot.standing_speed``) or moved.
COLLISION_KINDS = (
    "none",
    "wall",
    "robot_into_person",
    "person_into_standing_robot",
    "person_into_moving_robot",
)
NO_COLLISION, WALL, ROBOT_INTO_PERSON, PERSON_INTO_STANDING, PERSON_INTO_MOVING = range(5)


@dataclass(frozen=True)
class RouteConfig:
    """How episode routes are drawn; defaults live in ``conf/map/``."""

    min_length: float  # m, shortest-path length from start to goal


class World:
    """``B`` environments sharing one static map, stepped together.

    State (all batch-first): ``robot`` (:class:`RobotState`), ``crowd`` (:class:`CrowdState`),
    ``goal [B]`` index of the goal place in ``fields``, ``collided [B]`` bool,
    ``collision_kind [B]`` int8 (index into :data:`COLLISION_KINDS`, kept from the first contact
    until reset), ``ranges [B, N]``, ``side_clearance [B, 2]``.

    Routes are sampled (``RouteConfig``) unless ``fixed_routes`` are given (``map.routes``):
    then env ``i`` always drives route ``route_index[i] = i mod R`` from its start pose (yaw
    included) to its goal, ``route_goal [R]`` being the goals' indices in ``fields``. With the
    fields of several maps laid side by side (:mod:`ptdrl.envs.world.spread`), env ``i`` drives
    map ``env_tile[i] = i mod N`` (its routes and its crowd stay on that map).
    """

    # What changes as the world steps (ptdrl.envs.runtime_state); the rest is built from config.
    RUNTIME_STATE = (
        "generator",
        "robot",
        "crowd",
        "goal",
        "collided",
        "collision_kind",
        "ranges",
        "side_clearance",
    )

    def __init__(
        self,
        occ_map: OccupancyMap,
        fields: GoalFields,
        crowd: CrowdConfig,
        robot: RobotConfig,
        lidar: LidarConfig,
        routes: RouteConfig,
        batch_size: int,
        seed: int = 0,
        device: torch.device | str = "cpu",
        compile: bool = False,
        fixed_routes: FixedRoutes | None = None,
        replicas: int = 1,
    ) -> None:
        """``compile``: ``torch.compile`` the robot's and the crowd's motion and the lidar's first
        phase (fixed-shape tensor code: ~2x faster on CPU, equal to eager up to float rounding,
        so trajectories differ slightly between the two; the first step compiles, a few seconds
        per batch shape). ``fixed_routes``: drive these instead of sampled routes (each checked:
        a free start, a free goal the planner reaches, ``MapError`` otherwise). ``replicas``: the
        batch is that many copies of ``batch_size / replicas`` envs, each drawing the random
        numbers (routes, crowds, noise) that a world of that size and ``seed`` would
        (:mod:`ptdrl.envs.world.replicas`): copies driven alike stay equal, and envs driven
        differently are paired episode by episode. Such a world resets all its envs at once."""
        if batch_size < 1:
            raise ValueError(f"World batch_size must be >= 1 environment, got {batch_size}")
        self.replicas = replicas
        self._replica_rows = replica_rows(batch_size, replicas)
        self.device = torch.device(device)
        self.map = occ_map.to(self.device)
        self.fields = fields.to(self.device)
        self.robot_cfg, self.lidar_cfg, self.route_cfg = robot, lidar, routes
        self.compile = compile
        self.crowd_model = Crowd(crowd, self.map, self.fields, compile, replicas)
        self._move_robot = (
            torch.compile(self._move_robot_eager, dynamic=False)
            if compile
            else self._move_robot_eager
        )
        self.batch_size = batch_size
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self.beam_angles = lidar.beam_angles(self.device)
        self.routes = None if fixed_routes is None else fixed_routes.to(self.device)
        self.route_index: torch.Tensor | None = None  # [B] fixed route of each env
        # [B] the map (tile) each env drives, with the fields of several maps (map.pool spread)
        self.env_tile: torch.Tensor | None = None
        if self.fields.num_tiles > 1:
            self.env_tile = tile(self.fields.env_tiles(self._replica_rows), replicas)
        if self.routes is not None:
            self.route_index = tile(self.routes.env_routes(self._replica_rows), replicas)
            self.route_goal = self._check_fixed_routes()
            if len(self.routes) > self._replica_rows:
                log.warning(
                    "%s: %d routes, but only the first %d are driven (one per env of the batch)",
                    self.routes.source,
                    len(self.routes),
                    self._replica_rows,
                )
        self.robot: RobotState
        self.crowd: CrowdState
        self.reset()

    def seed(self, seed: int) -> None:
        """Re-seed the world's random generator (routes, crowd, noise)."""
        self.generator.manual_seed(seed)

    # --- reset ---------------------------------------------------------------------------------

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """New routes, robots at rest facing their path, and fresh crowds for the envs in
        ``mask [B]`` (all if None). Other envs are untouched. With fixed routes, each env of
        ``mask`` starts its own route again, at its start pose."""
        b = self.batch_size
        if mask is None:
            mask = torch.ones(b, dtype=torch.bool, device=self.device)
        n = int(mask.sum())
        if n == 0:
            return
        if self.replicas > 1 and n < b:
            raise ValueError(
                f"a World of {self.replicas} replicas resets all its {b} envs at once, not {n}"
            )
        drawn = mask  # the envs whose routes and crowds are drawn: a replicated world's first copy
        if self.replicas > 1:
            drawn = torch.arange(b, device=self.device) < self._replica_rows
        m = int(drawn.sum())
        if self.routes is None:
            tiles = None if self.env_tile is None else self.env_tile[drawn]
            start, goal = self.fields.sample_routes(
                m, self.route_cfg.min_length, self.generator, tiles
            )
            toward = self.fields.waypoint(goal, start) - start
            heading = torch.atan2(toward[:, 1], toward[:, 0])
        else:
            which = self.route_index[drawn]  # [m]
            start, yaw = self.routes.start[which], self.routes.yaw[which]
            heading = torch.atan2(yaw.sin(), yaw.cos())
            goal = self.route_goal[which]
        humans = self.crowd_model.sample(m, start, self.generator)
        if self.replicas > 1:  # (the first copy's draws, for every copy)
            start, heading, goal = (tile(x, self.replicas) for x in (start, heading, goal))
            fields = CrowdState.__dataclass_fields__
            humans = CrowdState(**{k: tile(getattr(humans, k), self.replicas) for k in fields})
        zeros = torch.zeros(n, device=self.device)
        if not hasattr(self, "robot"):
            self.robot = RobotState(start, heading, zeros, zeros.clone())
            self.crowd = humans
            self.goal = goal
            self.collided = torch.zeros(b, dtype=torch.bool, device=self.device)
            self.collision_kind = torch.zeros(b, dtype=torch.int8, device=self.device)
        else:
            for name, value in (("pos", start), ("heading", heading), ("v", zeros), ("w", zeros)):
                getattr(self.robot, name)[mask] = value
            for name in CrowdState.__dataclass_fields__:
                getattr(self.crowd, name)[mask] = getattr(humans, name)
            self.goal[mask] = goal
            self.collided[mask] = False
            self.collision_kind[mask] = NO_COLLISION
        if hasattr(self, "ranges"):
            self.ranges[mask], self.side_clearance[mask] = self._scan(mask)
        else:
            self.ranges, self.side_clearance = self._scan()

    def new_goals(self, mask: torch.Tensor) -> None:
        """Send the robots in ``mask [B]`` on to another goal place, at least the route length
        away along a path if one is (else any reachable place): multi-goal episodes.

        A goal is drawn for every env and kept where ``mask`` is set, so that the random numbers
        drawn do not depend on which envs arrived (call it every step, as ``NavEnv`` does).
        Not in a replicated world: the draw's weights depend on where each robot is."""
        if self.replicas > 1:
            raise ValueError("multi-goal episodes (new_goals) cannot run in a replicated World")
        dist = self.fields.distance_to_goals(self.fields.flat_cell(self.robot.pos))  # [B, K]
        far = torch.isfinite(dist) & (dist >= self.route_cfg.min_length)
        weights = torch.where(far.any(1, keepdim=True), far, torch.isfinite(dist) & (dist > 0))
        drawn = torch.multinomial(weights.float() + 1e-12, 1, generator=self.generator)[:, 0]
        self.goal = torch.where(mask, drawn, self.goal)

    def _check_fixed_routes(self) -> torch.Tensor:
        """The goal indices ``[R]`` of the fixed routes in ``fields``, after checking every route:
        the robot's disk at the start clears the obstacles, the goal is free, the straight way
        from the start onto the planning grid is clear, the planner has a path to the goal, and
        that path ends within the goal tolerance. A ``MapError`` naming the routes file, the route
        and the point otherwise."""
        routes, fields, occ, radius = self.routes, self.fields, self.map, self.robot_cfg.radius
        goal_index = fields.fixed_goal_indices(len(routes))
        start_gap = occ.distance(routes.start)[0]  # [R] m to the nearest obstacle
        start_out = occ.is_occupied(routes.start)
        goal_gap = occ.distance(routes.goal)[0]
        goal_out = occ.is_occupied(routes.goal)
        entry_cell = fields.flat_cell(routes.start)  # where the planner's paths begin
        entry = fields.cell_xy(entry_cell)
        span = float((entry - routes.start).norm(dim=-1).max())
        t = torch.linspace(
            0.0, 1.0, max(2, math.ceil(span / occ.resolution) + 1), device=self.device
        )
        way = routes.start[:, None] + t[None, :, None] * (entry - routes.start)[:, None]
        onto_grid = occ.distance(way)[0].amin(1) >= radius  # [R]
        length = fields.distance_from_cell(goal_index, entry_cell)  # [R] m, inf: no path
        end_gap = (fields.goals[goal_index] - routes.goal).norm(dim=-1)  # [R] m
        for k in range(len(routes)):
            where = f"{routes.source}: route {k}"
            sx, sy = routes.start[k].tolist()
            gx, gy = routes.goal[k].tolist()
            if bool(start_out[k]) or float(start_gap[k]) < radius:
                raise MapError(
                    f"{where}: the start ({sx:g}, {sy:g}) m is not free: the robot's disk "
                    f"(robot.radius {radius} m) overlaps an obstacle or lies outside the map "
                    f"({float(start_gap[k]):.2f} m from the nearest obstacle)"
                )
            if float((routes.goal[k] - routes.start[k]).norm()) <= float(routes.goal_tolerance[k]):
                raise MapError(
                    f"{where}: the start ({sx:g}, {sy:g}) m is already within the goal tolerance "
                    f"{float(routes.goal_tolerance[k]):g} m of the goal ({gx:g}, {gy:g}) m"
                )
            if bool(goal_out[k]) or float(goal_gap[k]) <= 0:
                raise MapError(
                    f"{where}: the goal ({gx:g}, {gy:g}) m lies in an obstacle or outside the map"
                )
            if not (bool(onto_grid[k]) and math.isfinite(float(length[k]))):
                raise MapError(
                    f"{where}: the planner finds no path from the start ({sx:g}, {sy:g}) m to the "
                    f"goal ({gx:g}, {gy:g}) m (paths keep map.planning_clearance from obstacles)"
                )
            if float(end_gap[k]) > float(routes.goal_tolerance[k]):
                raise MapError(
                    f"{where}: the planner's paths end {float(end_gap[k]):.2f} m from the goal "
                    f"({gx:g}, {gy:g}) m, farther than its goal tolerance "
                    f"{float(routes.goal_tolerance[k]):g} m (the goal is closer to obstacles than "
                    f"map.planning_clearance)"
                )
        return goal_index

    # --- step ----------------------------------------------------------------------------------

    def step(self, cmd_v: torch.Tensor, cmd_w: torch.Tensor, dt: float) -> None:
        """Advance every env by ``dt`` s under velocity commands ``cmd_v, cmd_w [B]`` (m/s, rad/s):
        the robot moves, the crowd moves (reacting to the robot), the lidar scans. A contact
        found while the robot moves is the robot's (wall or person); one found after the crowd
        moved is a person's (:data:`COLLISION_KINDS`)."""
        self.step_robot(cmd_v, cmd_w, dt)
        r = self.robot
        self.crowd_model.step(
            self.crowd, dt, r.pos, r.velocity_xy, self.robot_cfg.radius, self.generator
        )
        touched = disk_hits_disks(r.pos, self.robot_cfg.radius, self.crowd.pos, self.crowd.radius)
        standing = r.v.abs() < self.robot_cfg.standing_speed
        person_kind = torch.where(standing, PERSON_INTO_STANDING, PERSON_INTO_MOVING)
        new = touched & ~self.collided
        self.collision_kind = torch.where(new, person_kind.to(torch.int8), self.collision_kind)
        self.collided |= touched
        self.update_scan()

    def step_robot(self, cmd_v: torch.Tensor, cmd_w: torch.Tensor, dt: float) -> None:
        """Move the robots: they reach the commanded twist within their acceleration limits and
        move in ``collision_substeps`` arcs; at the first sub-step whose pose overlaps a wall or a
        human a robot stops there, ``collided`` is set and ``collision_kind`` says which (a wall
        wins a tie; a person touching a robot slower than ``standing_speed`` is the person's
        contact). Collided robots stay put until reset."""
        r = self.robot
        r.pos, r.heading, r.v, r.w, self.collided, self.collision_kind = self._move_robot(
            r.pos,
            r.heading,
            r.v,
            r.w,
            self.collided,
            self.collision_kind,
            cmd_v,
            cmd_w,
            self.crowd.pos,
            self.crowd.radius,
            dt,
        )

    def _move_robot_eager(
        self,
        pos: torch.Tensor,
        heading: torch.Tensor,
        v: torch.Tensor,
        w: torch.Tensor,
        collided: torch.Tensor,
        kind: torch.Tensor,
        cmd_v: torch.Tensor,
        cmd_w: torch.Tensor,
        humans: torch.Tensor,
        human_radius: torch.Tensor,
        dt: float,
    ) -> tuple[torch.Tensor, ...]:
        """:meth:`step_robot` on tensors: new ``(pos, heading, v, w, collided, kind)``."""
        cfg = self.robot_cfg
        v, w = limit_command(v, w, cmd_v, cmd_w, cfg, dt)
        hit = collided
        v = torch.where(hit, 0.0, v)
        w = torch.where(hit, 0.0, w)
        sub = dt / cfg.collision_substeps
        # A person touching a robot that stands was not driven into: it is the person's contact.
        with_person = torch.where(
            v.abs() < cfg.standing_speed, PERSON_INTO_STANDING, ROBOT_INTO_PERSON
        ).to(kind.dtype)
        for _ in range(cfg.collision_substeps):
            new_pos, new_heading = integrate_unicycle(pos, heading, v, w, sub)
            wall = disk_hits_map(self.map, new_pos, cfg.radius)
            person = disk_hits_disks(new_pos, cfg.radius, humans, human_radius)
            now_hit = ~hit & (wall | person)
            kind = torch.where(now_hit, torch.where(wall, WALL, with_person).to(kind.dtype), kind)
            pos = torch.where(hit[:, None], pos, new_pos)
            heading = torch.where(hit, heading, new_heading)
            hit = hit | now_hit
        return pos, heading, torch.where(hit, 0.0, v), torch.where(hit, 0.0, w), hit, kind

    def update_scan(self) -> None:
        """Scan from every robot's current pose (``ranges [B, N]``, ``side_clearance [B, 2]``)."""
        self.ranges, self.side_clearance = self._scan()

    def _scan(self, mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Lidar ranges ``[B, N]`` and the static side clearance ``[B, 2]`` (m, walls only, to the
        left and the right of the heading, capped at the lidar's range; ground truth for the
        corridor context), or ``[mask.sum(), ...]`` for the envs in ``mask``."""
        r, c = self.robot, self.crowd
        envs = slice(None) if mask is None else mask
        return scan(
            self.lidar_cfg,
            self.map,
            r.pos[envs],
            r.heading[envs],
            c.pos[envs],
            c.radius[envs],
            self.generator,
            side_rays=True,
            compiled=self.compile and mask is None,  # (a compiled cast per batch shape)
            replicas=self.replicas,  # (a replicated world's mask, if any, holds every env)
        )

    # --- ground truth --------------------------------------------------------------------------

    @property
    def goal_xy(self) -> torch.Tensor:
        """Goal positions ``[B, 2]`` (m): the goal places', or the fixed routes' own goals (the
        places the planner's paths end at lie within the goal tolerance of them)."""
        if self.routes is not None:
            return self.routes.goal[self.route_index]
        return self.fields.goals[self.goal]

    def distance_to_goal(self) -> torch.Tensor:
        """Remaining shortest-path length (m) ``[B]`` from each robot to its goal."""
        return self.fields.distance_to_goal(self.goal, self.robot.pos)

    def nearest_human_distance(self) -> torch.Tensor:
        """Gap (m) ``[B]`` between the robot's disk and the nearest human disk (inf if none)."""
        if self.crowd.pos.shape[1] == 0:
            return torch.full((self.batch_size,), torch.inf, device=self.device)
        gap = (self.crowd.pos - self.robot.pos[:, None]).norm(dim=-1) - self.crowd.radius
        return (gap - self.robot_cfg.radius).amin(-1)
