"""Social-force crowd (Helbing & Molnár 1995), batched over environments and humans.

Every tensor is ``[B, H, ...]`` (``B`` environments, ``H`` humans each, ``H = 0`` allowed). Humans
walk between goal places along geodesic shortest paths (re-planned on arrival), repel each other
and the robot with the elliptical pedestrian potential, and repel walls through the map's
distance field (so the force does not depend on how walls are sampled). Position-level guards
after each sub-step keep every human out of the walls, off the robot's body
(``robot_clearance``) and, optionally, out of each other.

People see the robot (``docs/crowd.md`` compares this with pedsim_ros and the literature): the
robot repels like a person whose gap is seen ``robot_distance_scale`` times smaller (pedsim_ros's
``robotPosDiffScalingFactor``), with the robot's own velocity in the ellipse (people anticipate
its motion), weighted by ``robot_factor``; and nobody steps into the robot: the guard moves a
person who would overlap the robot back to ``robot_clearance`` from its body. A contact with a
person therefore happens when the robot drives into one (or a crowd squeezes one against it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from ptdrl.config import require
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.replicas import draw_replicated


@dataclass(frozen=True)
class CrowdConfig:
    """Crowd parameters (units: m, s, m/s, m²/s²); defaults live in ``conf/crowd/``."""

    num_humans: int  # per environment
    wheelchair_fraction: float  # share of humans that are wheelchairs
    radius: float  # walking human body radius
    wheelchair_radius: float
    speed_mean: float  # preferred walking speed
    speed_std: float
    speed_min: float
    speed_max: float
    wheelchair_speed: float  # preferred speed of wheelchairs
    relaxation_time: float  # tau
    ped_v0: float  # V0 of the pedestrian potential
    ped_sigma: float  # sigma of the pedestrian potential
    ellipse_time: float  # step time Δt of the elliptical potential (s)
    side_preference: float  # keep-right evasion, as a fraction of the braking repulsion
    body_radius_factor: float  # the potential sees b - factor * (r_a + r_b); 0 = point agents
    fov_deg: float  # field of view (full angle)
    fov_factor: float  # weight of forces from outside the field of view
    wall_u0: float  # U0 of the wall potential
    wall_r: float  # R of the wall potential
    robot_factor: float  # scale of the robot's repulsion on humans (1 = like a human)
    robot_distance_scale: float  # the robot's gap is seen this many times smaller (1 = a person)
    robot_clearance: float  # m: people never step closer than this to the robot's body
    max_speed_factor: float  # speed cap = factor * preferred speed
    substeps: int  # crowd sub-steps per world step
    arrival_distance: float  # a goal is reached within this path distance
    stuck_time: float  # re-plan after this long below ``stuck_speed``
    stuck_speed: float
    spawn_clearance: float  # min distance of a spawned human to walls (beyond its radius)
    robot_spawn_distance: float  # min distance of spawned humans to the robot
    resolve_overlaps: bool  # push overlapping humans apart after each sub-step
    noise_std: float  # std of a random force (m/s²) that breaks symmetric deadlocks
    max_density: float  # persons per m² of walkable floor; a denser crowd is refused

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"crowd.{f.name} must be a finite number, got {value}")
        if self.num_humans < 0:
            raise ValueError(f"crowd.num_humans must be >= 0, got {self.num_humans}")
        if self.substeps < 1:
            raise ValueError(f"crowd.substeps must be >= 1, got {self.substeps}")
        if not 0.0 <= self.wheelchair_fraction <= 1.0:
            raise ValueError(
                f"crowd.wheelchair_fraction must be in [0, 1], got {self.wheelchair_fraction}"
            )
        positive = ("radius", "wheelchair_radius", "relaxation_time", "ped_sigma", "wall_r")
        checks = {name: (getattr(self, name) > 0.0, "> 0") for name in positive}
        checks |= {
            "speed_min": (
                0.0 <= self.speed_min <= self.speed_max,
                f"in [0, crowd.speed_max = {self.speed_max}]",
            ),
            "robot_factor": (self.robot_factor >= 0.0, ">= 0"),
            "robot_distance_scale": (
                self.robot_distance_scale >= 1.0,
                ">= 1 (1: the robot is seen like a person)",
            ),
            "robot_clearance": (self.robot_clearance >= 0.0, ">= 0 m"),
            "fov_deg": (0.0 < self.fov_deg <= 360.0, "in (0, 360] degrees"),
            "fov_factor": (0.0 <= self.fov_factor <= 1.0, "in [0, 1]"),
        }
        require("crowd", self, checks)


@dataclass
class CrowdState:
    """Batched humans. ``pos``/``vel`` ``[B, H, 2]`` (m, m/s); the rest ``[B, H]``."""

    pos: torch.Tensor
    vel: torch.Tensor
    radius: torch.Tensor
    pref_speed: torch.Tensor
    goal: torch.Tensor  # int64 index into the goal fields
    slow_time: torch.Tensor  # seconds spent below the stuck speed
    is_wheelchair: torch.Tensor


class Crowd:
    """Samples and advances a batched social-force crowd on one map."""

    def __init__(
        self,
        cfg: CrowdConfig,
        occ_map: OccupancyMap,
        fields: GoalFields,
        compile: bool = False,
        replicas: int = 1,
    ) -> None:
        """``compile``: ``torch.compile`` the forces and integration of a sub-step (see
        :class:`~ptdrl.envs.world.world.World`). ``replicas``: the batches stepped are that many
        copies of one batch, and each step's random numbers are drawn for one copy and repeated
        (:mod:`ptdrl.envs.world.replicas`; :meth:`sample` draws for what it is asked)."""
        self.cfg = cfg
        self.replicas = replicas
        self.map = occ_map
        self.fields = fields
        self.device = fields.device
        # Spawn cells: traversable planning cells far enough from walls for a wheelchair.
        centres = fields.cell_xy(torch.arange(fields.traversable.numel(), device=self.device))
        sdf, _ = occ_map.distance(centres)
        ok = fields.traversable.reshape(-1) & (
            sdf > max(cfg.radius, cfg.wheelchair_radius) + cfg.spawn_clearance
        )
        self.spawn_cells = ok.nonzero().squeeze(-1)
        # Fields of several maps (map.pool every: spread): an env's people keep to its own map,
        # so their spawn cells and goals are drawn among that map's.
        self.tiled = fields.num_tiles > 1
        if self.tiled:
            self.spawn_offset, self.spawn_count = fields.group_by_tile(self.spawn_cells)
            self._most_goals = int(fields.tile_goal_count.max())  # (goals of the largest map)
        if cfg.num_humans > 0 and (
            self.spawn_count.min() == 0 if self.tiled else self.spawn_cells.numel() == 0
        ):
            raise ValueError(
                f"{occ_map.name}: no free cell can hold a human (crowd.spawn_clearance)"
            )
        walkable = fields.traversable.reshape(fields.num_tiles, -1).sum(1).min()
        floor = float(walkable) * fields.resolution**2  # m², walkable (the smallest map's)
        if cfg.num_humans > cfg.max_density * floor:
            raise ValueError(
                f"crowd.num_humans={cfg.num_humans} on {occ_map.name}: {cfg.num_humans / floor:.2f} "
                f"persons per m² of its {floor:.0f} m² of walkable floor, more than "
                f"crowd.max_density={cfg.max_density} (at most {int(cfg.max_density * floor)})"
            )
        self._cos_half_fov = math.cos(math.radians(cfg.fov_deg) / 2)
        self._pair_weights: dict[tuple[int, str], torch.Tensor] = {}  # see _pair_weight
        self._gap_scales: dict[tuple[int, str], torch.Tensor] = {}  # see _gap_scale
        self._move = torch.compile(self._move_eager, dynamic=False) if compile else self._move_eager

    # --- sampling ------------------------------------------------------------------------------

    def sample(
        self, n_envs: int, robot_pos: torch.Tensor, generator: torch.Generator
    ) -> CrowdState:
        """New humans at rest for ``n_envs`` envs, away from ``robot_pos [n_envs, 2]``."""
        cfg, dev, h = self.cfg, self.device, self.cfg.num_humans
        pos = self._spawn_positions(n_envs, robot_pos, generator)
        wheel = torch.rand(n_envs, h, generator=generator, device=dev) < cfg.wheelchair_fraction
        speed = cfg.speed_mean + cfg.speed_std * torch.randn(
            n_envs, h, generator=generator, device=dev
        )
        speed = speed.clamp(cfg.speed_min, cfg.speed_max)
        speed = torch.where(wheel, torch.full_like(speed, cfg.wheelchair_speed), speed)
        radius = torch.where(
            wheel,
            torch.full_like(speed, cfg.wheelchair_radius),
            torch.full_like(speed, cfg.radius),
        )
        if self.tiled:  # a goal of the env's own map
            t = self.fields.tile_of_xy(robot_pos)[:, None]  # [n, 1]
            offset, count = self.fields.tile_goal_offset[t], self.fields.tile_goal_count[t]
            u = torch.rand(n_envs, h, generator=generator, device=dev)
            goal = offset + (u * count).long().clamp(max=count - 1)
        else:
            goal = torch.randint(
                self.fields.num_goals, (n_envs, h), generator=generator, device=dev
            )
        return CrowdState(
            pos=pos,
            vel=torch.zeros(n_envs, h, 2, device=dev),
            radius=radius,
            pref_speed=speed,
            goal=goal,
            slow_time=torch.zeros(n_envs, h, device=dev),
            is_wheelchair=wheel,
        )

    def _spawn_positions(
        self, n_envs: int, robot_pos: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        """Draw ``[n_envs, H, 2]`` positions; a few candidate rounds keep humans off the robot
        and off each other (vectorised rejection sampling, the last round accepted as is)."""
        cfg, dev, h = self.cfg, self.device, self.cfg.num_humans
        n_cand = 8
        if self.tiled:  # a spawn cell of the env's own map
            t = self.fields.tile_of_xy(robot_pos)[:, None, None]  # [n, 1, 1]
            offset, count = self.spawn_offset[t], self.spawn_count[t]
            u = torch.rand(n_envs, h, n_cand, generator=generator, device=dev)
            idx = offset + (u * count).long().clamp(max=count - 1)
        else:
            idx = torch.randint(
                self.spawn_cells.numel(), (n_envs, h, n_cand), generator=generator, device=dev
            )
        cand = self.fields.cell_xy(self.spawn_cells[idx])  # [n, H, C, 2]
        jitter = (
            torch.rand(cand.shape, generator=generator, device=dev) - 0.5
        ) * self.fields.resolution
        cand = cand + jitter * 0.5
        far = (cand - robot_pos[:, None, None, :]).norm(dim=-1) > cfg.robot_spawn_distance
        # Prefer the first candidate that is far from the robot.
        score = far.float() + torch.linspace(0.5, 0.0, n_cand, device=dev)
        choice = score.argmax(-1)
        return cand.gather(2, choice[..., None, None].expand(-1, -1, 1, 2)).squeeze(2)

    # --- dynamics ------------------------------------------------------------------------------

    def step(
        self,
        state: CrowdState,
        dt: float,
        robot_pos: torch.Tensor,
        robot_vel: torch.Tensor,
        robot_radius: float,
        generator: torch.Generator,
    ) -> CrowdState:
        """Advance ``state`` by ``dt`` seconds in ``cfg.substeps`` sub-steps (in place, returned).

        ``robot_pos``/``robot_vel``: ``[B, 2]`` (m, m/s): people see the robot and keep off it.
        """
        if state.pos.shape[1] == 0:
            return state
        h = dt / self.cfg.substeps
        for _ in range(self.cfg.substeps):
            self._substep(state, h, robot_pos, robot_vel, robot_radius, generator)
        return state

    def _substep(
        self,
        s: CrowdState,
        dt: float,
        robot_pos: torch.Tensor,
        robot_vel: torch.Tensor,
        robot_radius: float,
        generator: torch.Generator,
    ) -> None:
        cfg = self.cfg
        cell = self.fields.flat_cell(s.pos)  # planning cells of the humans, for both lookups
        self._replan(s, cell, generator)
        target = self.fields.waypoint_from_cell(s.goal, cell)
        noise = None
        if cfg.noise_std > 0:
            noise = cfg.noise_std * draw_replicated(
                lambda shape: torch.randn(shape, generator=generator, device=s.vel.device),
                s.vel.shape,
                self.replicas,
            )
        weight = self._pair_weight(s.pos.shape[1], s.pos.device)
        gap_scale = self._gap_scale(s.pos.shape[1], s.pos.device)
        s.pos, s.vel = self._move(
            s, target, noise, weight, gap_scale, robot_pos, robot_vel, robot_radius, dt
        )
        s.slow_time = torch.where(
            s.vel.norm(dim=-1) < cfg.stuck_speed, s.slow_time + dt, torch.zeros_like(s.slow_time)
        )

    def _move_eager(
        self,
        s: CrowdState,
        target: torch.Tensor,
        noise: torch.Tensor | None,
        pair_weight: torch.Tensor,
        gap_scale: torch.Tensor,
        robot_pos: torch.Tensor,
        robot_vel: torch.Tensor,
        robot_radius: float,
        dt: float,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Forces, velocity cap, overlap resolution, the robot guard and wall projection of one
        sub-step: new ``(pos, vel)``."""
        cfg = self.cfg
        e = _unit(target - s.pos)
        force = (s.pref_speed[..., None] * e - s.vel) / cfg.relaxation_time
        force = force + self._pedestrian_force(
            s, e, pair_weight, gap_scale, robot_pos, robot_vel, robot_radius
        )
        sdf, grad = self.map.distance(s.pos)
        wall = torch.exp((-sdf / cfg.wall_r).clamp_min(_MIN_EXPONENT))
        force = force + (cfg.wall_u0 / cfg.wall_r) * wall[..., None] * grad
        if noise is not None:
            force = force + noise
        vel = s.vel + force * dt
        cap = cfg.max_speed_factor * s.pref_speed
        speed = vel.norm(dim=-1)
        vel = vel * torch.clamp(cap / speed.clamp_min(1e-9), max=1.0)[..., None]
        pos = s.pos + vel * dt
        if cfg.resolve_overlaps:
            pos = self._separate(pos, s.radius)
        pos, vel = self._keep_off_robot(pos, vel, s.radius, robot_pos, robot_radius)
        return self._keep_out_of_walls(pos, vel, s.radius)

    def _replan(self, s: CrowdState, cell: torch.Tensor, generator: torch.Generator) -> None:
        """Pick a new goal where a human (in planning ``cell [B, H]``) arrived or has been stuck
        too long."""
        to_go = self.fields.distance_from_cell(s.goal, cell)
        done = (to_go < self.cfg.arrival_distance) | (s.slow_time > self.cfg.stuck_time)
        # Drawn every sub-step, whether anyone arrived or not: the generator is the batch's, so a
        # draw made only when some env's human arrived would shift every other env's random
        # numbers, and an env's world would depend on the others' (NavEnv.skip_envs needs not).
        f = self.fields
        k = self._most_goals if self.tiled else f.num_goals
        shift = draw_replicated(
            lambda shape: torch.randint(
                1, max(k, 2), shape, generator=generator, device=s.goal.device
            ),
            s.goal.shape,
            self.replicas,
        )
        if self.tiled:  # another goal of the same map
            t = f.goal_tile[s.goal]
            offset, count = f.tile_goal_offset[t], f.tile_goal_count[t]
            new_goal = offset + (s.goal - offset + shift) % count
        else:
            new_goal = (s.goal + shift) % max(k, 1)
        s.goal = torch.where(done, new_goal, s.goal)
        s.slow_time = torch.where(done, torch.zeros_like(s.slow_time), s.slow_time)

    def _pedestrian_force(
        self,
        s: CrowdState,
        e: torch.Tensor,
        pair_weight: torch.Tensor,
        gap_scale: torch.Tensor,
        robot_pos: torch.Tensor,
        robot_vel: torch.Tensor,
        robot_radius: float,
    ) -> torch.Tensor:
        """Repulsion from other humans and the robot: ``-grad V0 exp(-b/sigma)`` with
        Helbing's ellipse ``2b = sqrt((|r| + |r - s|)^2 - |s|^2)``, ``s = v_beta Δt``,
        weighted by the field of view of the affected human. The robot's gap is multiplied by
        ``gap_scale``'s last entry (``1 / robot_distance_scale``) in the exponent, not in the
        amplitude ``V0 / sigma``: at every gap >= 0 it pushes at least as hard as a person.
        ``[B, H, 2]``."""
        cfg = self.cfg
        # Component-wise on contiguous [B, H, H+1] tensors (the robot is the last "other").
        px, py = s.pos[..., 0], s.pos[..., 1]
        ox = torch.cat([px, robot_pos[:, :1]], 1)[:, None, :]
        oy = torch.cat([py, robot_pos[:, 1:]], 1)[:, None, :]
        sx = (torch.cat([s.vel[..., 0], robot_vel[:, :1]], 1) * cfg.ellipse_time)[:, None, :]
        sy = (torch.cat([s.vel[..., 1], robot_vel[:, 1:]], 1) * cfg.ellipse_time)[:, None, :]
        rx = px[:, :, None] - ox  # [B, H, H+1], from the other agent to this human
        ry = py[:, :, None] - oy
        rn = torch.hypot(rx, ry).clamp_min(1e-6)
        rsx, rsy = rx - sx, ry - sy
        rsn = torch.hypot(rsx, rsy).clamp_min(1e-6)
        sum_n = rn + rsn
        b = 0.5 * (sum_n * sum_n - (sx * sx + sy * sy)).clamp_min(1e-12).sqrt()
        # The potential acts on the gap between bodies: b minus the two radii (with point
        # agents, V0 = 2.1 m²/s² cannot keep two 0.25 m bodies from overlapping head-on).
        others_r = torch.cat([s.radius, torch.full_like(s.radius[:, :1], robot_radius)], 1)
        gap = b - cfg.body_radius_factor * (s.radius[:, :, None] + others_r[:, None, :])
        # f = -dV/db * grad b, grad b = (|r| + |r-s|) / (4b) * (r/|r| + (r-s)/|r-s|)
        coef = (
            (cfg.ped_v0 / cfg.ped_sigma)
            * torch.exp((-gap * gap_scale / cfg.ped_sigma).clamp_min(_MIN_EXPONENT))
            * sum_n
            / (4 * b.clamp_min(1e-6))
        )
        # Field of view: full weight if the other agent is ahead (within fov/2 of e).
        ahead = -(e[..., 0, None] * rx + e[..., 1, None] * ry) >= rn * self._cos_half_fov
        weight = torch.where(ahead, 1.0, cfg.fov_factor) * pair_weight
        coef = coef * weight
        fx = (coef * (rx / rn + rsx / rsn)).sum(2)
        fy = (coef * (ry / rn + rsy / rsn)).sum(2)
        # Keep-right evasion: the part of the repulsion that brakes the walk (against e) is
        # also applied to the right of e, which breaks the head-on deadlock of the pure model.
        ex, ey = e[..., 0], e[..., 1]
        brake = (-(fx * ex + fy * ey)).clamp_min(0.0) * cfg.side_preference
        return torch.stack([fx + brake * ey, fy - brake * ex], -1)

    def _pair_weight(self, n_humans: int, device: torch.device) -> torch.Tensor:
        """``[H, H+1]``: 0 for a human with itself, ``robot_factor`` for the robot column."""
        key = (n_humans, str(device))
        if key not in self._pair_weights:
            w = (~torch.eye(n_humans, n_humans + 1, dtype=torch.bool, device=device)).float()
            w[:, -1] = self.cfg.robot_factor
            self._pair_weights[key] = w
        return self._pair_weights[key]

    def _gap_scale(self, n_humans: int, device: torch.device) -> torch.Tensor:
        """``[H+1]``: 1 for the humans, ``1 / robot_distance_scale`` for the robot column."""
        key = (n_humans, str(device))
        if key not in self._gap_scales:
            scale = torch.ones(n_humans + 1, device=device)
            scale[-1] = 1.0 / self.cfg.robot_distance_scale
            self._gap_scales[key] = scale
        return self._gap_scales[key]

    def _keep_off_robot(
        self,
        pos: torch.Tensor,
        vel: torch.Tensor,
        radius: torch.Tensor,
        robot_pos: torch.Tensor,
        robot_radius: float,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Nobody steps into the robot: a human closer than ``robot_clearance`` to the robot's
        body moves back to that gap along the centre line, and loses its velocity component
        towards the robot. ``pos, vel [B, H, 2]``, ``radius [B, H]``, ``robot_pos [B, 2]``."""
        rel = pos - robot_pos[:, None]
        dist = rel.norm(dim=-1)
        n = rel / dist.clamp_min(1e-9)[..., None]  # (_unit's formula, reusing the norm)
        depth = (radius + robot_radius + self.cfg.robot_clearance - dist).clamp_min(0.0)
        pos = pos + depth[..., None] * n
        into = (vel * n).sum(-1).clamp(max=0.0)
        vel = vel - torch.where(depth > 0, into, torch.zeros_like(into))[..., None] * n
        return pos, vel

    @staticmethod
    def _separate(pos: torch.Tensor, radius: torch.Tensor) -> torch.Tensor:
        """One Jacobi pass that pushes overlapping humans apart along their centre line:
        new ``pos``."""
        # Component-wise on contiguous [B, H, H] tensors (a trailing dim of 2 is slow on CPU).
        px, py = pos[..., 0], pos[..., 1]
        rx = px[:, :, None] - px[:, None, :]
        ry = py[:, :, None] - py[:, None, :]
        dist = (rx * rx + ry * ry).sqrt()
        min_d = radius[:, :, None] + radius[:, None, :]
        overlap = (min_d - dist).clamp_min(0.0)
        overlap.diagonal(dim1=1, dim2=2).zero_()
        scale = 0.5 * overlap / dist.clamp_min(1e-6)
        return pos + torch.stack([(scale * rx).sum(2), (scale * ry).sum(2)], -1)

    def _keep_out_of_walls(
        self, pos: torch.Tensor, vel: torch.Tensor, radius: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Project humans whose body overlaps a wall back along the distance gradient and drop
        the velocity component into the wall: new ``(pos, vel)``. Two passes handle corners."""
        for _ in range(2):
            sdf, grad = self.map.distance(pos)
            depth = (radius - sdf).clamp_min(0.0)
            # Eager: stop when nobody touches a wall (the passes would change nothing). Compiled:
            # no data-dependent branch, which would split the graph.
            if not torch.compiler.is_compiling() and not bool((depth > 0).any()):
                break
            n = _unit(grad)
            pos = pos + depth[..., None] * n
            into = (vel * n).sum(-1).clamp(max=0.0)
            vel = vel - torch.where(depth > 0, into, torch.zeros_like(into))[..., None] * n
        return pos, vel


# Exponents of the repulsions are clamped here: exp(-80) ~ 2e-35 is already nothing next to the
# other forces, and results below float32's normal range (exp(-88)) make torch.exp ~10x slower.
_MIN_EXPONENT = -80.0


def _unit(v: torch.Tensor) -> torch.Tensor:
    """Normalise ``[..., 2]`` vectors; zero vectors stay zero."""
    return v / v.norm(dim=-1, keepdim=True).clamp_min(1e-9)
