"""Ground-truth navigation context of each step (the paper's four APPLD contexts).

Rule (all thresholds are config, ``conf/env/``), first match wins:

* ``obstacles``: a human's body is within ``human_distance`` m of the robot's body;
* ``curve``: the global path turns by more than ``curve_angle_deg`` within the next
  ``curve_lookahead`` m (directions measured over ``curve_chord`` m to ignore grid zig-zags);
* ``corridor``: the static free width across the heading (left + right wall distance, plus the
  robot's own cell) is below ``corridor_width`` m;
* ``open`` otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ptdrl.envs.navstack.global_planner import GlobalPlan, point_spacing
from ptdrl.envs.world.lidar import raycast_static, side_angles
from ptdrl.envs.world.maps import OccupancyMap

CONTEXTS = ("open", "corridor", "curve", "obstacles")
OPEN, CORRIDOR, CURVE, OBSTACLES = range(4)


@dataclass(frozen=True)
class ContextConfig:
    human_distance: float  # m, body-to-body
    corridor_width: float  # m
    curve_angle_deg: float  # degrees
    curve_lookahead: float  # m along the path
    curve_chord: float  # m, chord used to measure path directions


def corridor_width(
    occ_map: OccupancyMap, pos: torch.Tensor, heading: torch.Tensor, max_range: float
) -> torch.Tensor:
    """Free width (m) ``[B]`` across the heading: static distance to the left plus to the right,
    each capped at ``max_range`` m."""
    b = pos.shape[0]
    side = side_angles(heading)  # [B, 2]
    dirs = torch.stack([side.cos(), side.sin()], -1).reshape(-1, 2)
    # Two rays per env: skipping sphere tracing (exact cell traversal from the start) is
    # cheaper for so few rays.
    ranges = raycast_static(occ_map, pos.repeat_interleave(2, 0), dirs, max_range, sphere_iters=0)
    return ranges.reshape(b, 2).sum(1)


def path_turn(
    points: torch.Tensor,
    lengths: torch.Tensor,
    progress: torch.Tensor,
    lookahead: float,
    chord: float,
    spacing: torch.Tensor | None = None,
) -> torch.Tensor:
    """Largest heading change (rad) ``[B]`` of the path within ``lookahead`` m after ``progress``.

    ``points [B, L, 2]`` are roughly evenly spaced polylines with ``lengths [B]`` valid points;
    ``spacing [B]``: their :func:`point_spacing` if known (e.g. ``GlobalPlan.spacing``).
    """
    b, length = points.shape[:2]
    if length < 2:
        return torch.zeros(b, device=points.device)
    spacing = point_spacing(points) if spacing is None else spacing
    k = (chord / spacing).ceil().long().clamp_min(1)  # chord in points
    n = (lookahead / spacing).ceil().long()
    offs = torch.arange(int(n.max()) + 1, device=points.device)[None]  # [1, N]
    last = (lengths - 1)[:, None]
    i0 = (progress[:, None] + offs).clamp(max=last)
    i1 = (i0 + k[:, None]).clamp(max=last)
    ar = torch.arange(b, device=points.device)[:, None]
    d = points[ar, i1] - points[ar, i0]  # [B, N, 2]
    ang = torch.atan2(d[..., 1], d[..., 0])
    moving = d.norm(dim=-1) > 1e-6
    diff = torch.remainder(ang - ang[:, :1] + math.pi, 2 * math.pi) - math.pi
    within = (offs <= n[:, None]) & moving & moving[:, :1]
    return torch.where(within, diff.abs(), 0.0).amax(1)


def ground_truth_contexts(
    cfg: ContextConfig,
    occ_map: OccupancyMap,
    pos: torch.Tensor,
    heading: torch.Tensor,
    human_gap: torch.Tensor,
    plan: GlobalPlan,
    side_clearance: torch.Tensor | None = None,
) -> torch.Tensor:
    """Context index ``[B]`` of robots at ``pos [B, 2]`` (m), ``heading [B]`` (rad), with the
    nearest human's body gap ``human_gap [B]`` (m) and their global ``plan``.
    ``side_clearance [B, 2]``: the static distances (m) to the left and the right if known
    (``World.side_clearance``, capped at a range >= ``corridor_width``); cast here if None."""
    if side_clearance is not None:
        # Capping each side at any range >= the threshold leaves the labels as they are.
        width = side_clearance.sum(1)
    else:
        # Rays capped at the threshold give the same labels as uncapped ones (a capped side
        # makes the sum reach the threshold) and stop early.
        width = corridor_width(occ_map, pos, heading, cfg.corridor_width)
    turn = path_turn(
        plan.points,
        plan.lengths,
        plan.progress,
        cfg.curve_lookahead,
        cfg.curve_chord,
        plan.spacing,
    )
    return context_labels(cfg, human_gap, width, turn)


def context_labels(
    cfg: ContextConfig,
    human_gap: torch.Tensor,
    width: torch.Tensor,
    turn: torch.Tensor,
) -> torch.Tensor:
    """Context index ``[B]`` (``CONTEXTS`` order) from the nearest human's body gap (m), the
    corridor width (m) and the path turn ahead (rad)."""
    label = torch.full_like(human_gap, OPEN, dtype=torch.long)
    label = torch.where(width < cfg.corridor_width, CORRIDOR, label)
    label = torch.where(turn > math.radians(cfg.curve_angle_deg), CURVE, label)
    return torch.where(human_gap <= cfg.human_distance, OBSTACLES, label)
