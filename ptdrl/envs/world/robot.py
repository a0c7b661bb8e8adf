"""Differential-drive (unicycle) robot with acceleration limits, and its collision test."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ptdrl.config import require
from ptdrl.envs.world.maps import OccupancyMap


@dataclass(frozen=True)
class RobotConfig:
    """Robot parameters; defaults (ROS/TurtleBot-like) live in ``conf/robot/``."""

    radius: float  # m
    acc_lim_x: float  # m/s²
    acc_lim_theta: float  # rad/s²
    collision_substeps: int  # sub-steps of the motion checked for collisions per world step
    standing_speed: float  # m/s: slower than this, the robot counts as standing (bookkeeping)

    def __post_init__(self) -> None:
        if self.radius <= 0 or self.acc_lim_x <= 0 or self.acc_lim_theta <= 0:
            raise ValueError(f"robot: radius and acceleration limits must be positive, got {self}")
        if self.collision_substeps < 1:
            raise ValueError("robot.collision_substeps must be >= 1")
        require("robot", self, {"standing_speed": (self.standing_speed >= 0, ">= 0 m/s")})


@dataclass
class RobotState:
    """Batched robot pose and twist: ``pos [B, 2]`` m, ``heading [B]`` rad, ``v, w [B]`` m/s, rad/s."""

    pos: torch.Tensor
    heading: torch.Tensor
    v: torch.Tensor
    w: torch.Tensor

    @property
    def velocity_xy(self) -> torch.Tensor:
        """World-frame linear velocity ``[B, 2]`` (m/s)."""
        return self.v[:, None] * torch.stack([self.heading.cos(), self.heading.sin()], -1)


def limit_command(
    v: torch.Tensor,
    w: torch.Tensor,
    cmd_v: torch.Tensor,
    cmd_w: torch.Tensor,
    cfg: RobotConfig,
    dt: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The velocities reached after ``dt`` s when commanding ``(cmd_v, cmd_w)`` from ``(v, w)``."""
    dv = cfg.acc_lim_x * dt
    dw = cfg.acc_lim_theta * dt
    return (
        torch.minimum(torch.maximum(cmd_v, v - dv), v + dv),
        torch.minimum(torch.maximum(cmd_w, w - dw), w + dw),
    )


def integrate_unicycle(
    pos: torch.Tensor,
    heading: torch.Tensor,
    v: torch.Tensor,
    w: torch.Tensor,
    dt: float | torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact constant-twist (arc) motion over ``dt``: returns ``(pos [..., 2], heading [...])``."""
    dtheta = w * dt
    small = dtheta.abs() < 1e-6
    safe_w = torch.where(small, torch.ones_like(w), w)
    dx_arc = v / safe_w * (torch.sin(heading + dtheta) - torch.sin(heading))
    dy_arc = -v / safe_w * (torch.cos(heading + dtheta) - torch.cos(heading))
    mid = heading + 0.5 * dtheta
    dx = torch.where(small, v * dt * torch.cos(mid), dx_arc)
    dy = torch.where(small, v * dt * torch.sin(mid), dy_arc)
    new_heading = torch.atan2(torch.sin(heading + dtheta), torch.cos(heading + dtheta))
    return pos + torch.stack([dx, dy], -1), new_heading


def disk_hits_map(occ_map: OccupancyMap, pos: torch.Tensor, radius: float) -> torch.Tensor:
    """True where a disk of ``radius`` m at ``pos [..., 2]`` overlaps an occupied cell ``[...]``."""
    sdf, _ = occ_map.distance(pos)
    return sdf < radius


def disk_hits_disks(
    pos: torch.Tensor, radius: float, others: torch.Tensor, others_radius: torch.Tensor
) -> torch.Tensor:
    """True where the disk at ``pos [B, 2]`` overlaps any of ``others [B, H, 2]`` (radii ``[B, H]``)."""
    if others.shape[1] == 0:
        return torch.zeros(pos.shape[0], dtype=torch.bool, device=pos.device)
    gap = (others - pos[:, None]).norm(dim=-1) - others_radius - radius
    return (gap < 0).any(-1)
