"""Global planner: the shortest path on the static map (inflated by the robot radius) and the
local goal handed to the local planner, like ``move_base``'s global plan pruned to the window.

Paths come from the geodesic fields of ``ptdrl.envs.world.geodesic`` (8-connected Dijkstra,
computed once per map), extracted once per episode per env, batched.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import torch

from ptdrl.envs.navstack.costmap import INSCRIBED, LocalCostmap
from ptdrl.envs.world.geodesic import GoalFields


@dataclass
class GlobalPlan:
    """Padded batched polylines: ``points [B, L, 2]`` (m), ``lengths [B]`` valid points,
    ``progress [B]`` index of the path point the robot has reached (monotone)."""

    points: torch.Tensor
    lengths: torch.Tensor
    progress: torch.Tensor

    @cached_property
    def spacing(self) -> torch.Tensor:
        """Smallest positive distance (m) ``[B]`` between consecutive points, at most 1 m
        (computed once per plan: ``points`` are only replaced, by :func:`merge_plans`)."""
        return point_spacing(self.points)

    @cached_property
    def path_length(self) -> torch.Tensor:
        """Length (m) ``[B]`` of each polyline, from its first point to its goal (once per plan;
        the padding repeats the goal and adds nothing)."""
        return (self.points[:, 1:] - self.points[:, :-1]).norm(dim=-1).sum(1)

    @property
    def goal(self) -> torch.Tensor:
        """Final point ``[B, 2]``."""
        last = (self.lengths - 1).clamp_min(0)
        return self.points[torch.arange(self.points.shape[0], device=last.device), last]


def point_spacing(points: torch.Tensor) -> torch.Tensor:
    """Smallest positive distance (m) ``[B]`` between consecutive points of ``[B, L, 2]``
    polylines, at most 1 m (1 m for single points)."""
    if points.shape[1] < 2:
        return torch.ones(points.shape[0], device=points.device)
    gap = (points[:, 1:] - points[:, :-1]).norm(dim=-1)
    return torch.where(gap > 0, gap, torch.inf).amin(1).clamp(max=1.0)


def plan_paths(fields: GoalFields, goal: torch.Tensor, start_xy: torch.Tensor) -> GlobalPlan:
    """Shortest paths from ``start_xy [B, 2]`` to goal places ``goal [B]`` (indices)."""
    points, lengths = fields.extract_paths(goal, start_xy)
    return GlobalPlan(points, lengths, torch.zeros_like(lengths))


def merge_plans(old: GlobalPlan, new: GlobalPlan, mask: torch.Tensor) -> GlobalPlan:
    """``old`` with the envs in ``mask [B]`` replaced by ``new`` (which holds ``mask.sum()`` rows)."""
    length = max(old.points.shape[1], new.points.shape[1])
    points = _pad_to(old.points, length).clone()
    points[mask] = _pad_to(new.points, length)
    lengths = old.lengths.clone()
    lengths[mask] = new.lengths
    progress = old.progress.clone()
    progress[mask] = new.progress
    return GlobalPlan(points, lengths, progress)


def _pad_to(points: torch.Tensor, length: int) -> torch.Tensor:
    """Pad ``[B, L, 2]`` polylines to ``length`` by repeating their last point."""
    extra = length - points.shape[1]
    if extra <= 0:
        return points
    return torch.cat([points, points[:, -1:].expand(-1, extra, -1)], 1)


def update_progress(plan: GlobalPlan, robot_xy: torch.Tensor, horizon: int) -> torch.Tensor:
    """Index of the nearest path point among the next ``horizon`` points ``[B]`` (monotone)."""
    length = plan.points.shape[1]
    ahead = torch.arange(min(horizon, length), device=robot_xy.device)[None]
    idx = plan.progress[:, None] + ahead  # [B, K]: only these points are candidates
    points = plan.points.gather(1, idx.clamp(max=length - 1)[..., None].expand(-1, -1, 2))
    dist = (points - robot_xy[:, None]).norm(dim=-1)
    dist = torch.where(idx < plan.lengths[:, None], dist, torch.inf)
    return plan.progress + dist.argmin(1)


def path_in_window(plan: GlobalPlan, cmap: LocalCostmap) -> tuple[torch.Tensor, torch.Tensor]:
    """The path points in window cells, ``(x, y) [B, L]`` (:meth:`LocalCostmap.world_to_window_xy`)."""
    return cmap.world_to_window_xy(plan.points[..., 0], plan.points[..., 1])


def local_goal(
    plan: GlobalPlan,
    cmap: LocalCostmap,
    margin_cells: float = 1.0,
    path_xy: tuple[torch.Tensor, torch.Tensor] | None = None,
    free: bool = False,
    reachable: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> torch.Tensor:
    """The furthest path point ``[B, 2]`` reachable from ``plan.progress`` without leaving the
    cost-map window (``margin_cells`` inside its border); the progress point if it is outside.
    ``path_xy``: :func:`path_in_window` if the caller has it (the DWA's path seed needs it too).

    ``free``: back off along that leading run to the furthest point whose cell is below the
    inscribed cost (unchanged if there is none). ROS's DWA takes the last path point in the
    window even inside an inflated person, and then rejects every rollout (the goal wavefront
    reaches no cell); move_base avoids it by re-planning the global path on a cost-map that
    holds the people. The plan here is static, so the free local goal stands in for that.

    ``reachable`` (with ``free``): ``mask [B] -> [B, S, S]`` bool, the cost-map cells the robots
    of ``mask`` can reach (:func:`~ptdrl.envs.navstack.dwa.reachable_from`; any value for the
    others). Where a path cell between the robot and the free goal is at or above the inscribed
    cost, the goal backs off further, to the furthest path point in a reachable cell; the other
    envs keep the free goal, which the unbroken path reaches (so the wavefront runs only where
    something lies on the path). Where people close the way across a narrow corridor, a free
    cell beyond them is no goal the DWA can score (its wavefront reaches no rollout, and the
    robot stands until they leave); the reachable one lets the robot draw up to them, as a
    move_base robot re-planning around them would."""
    size = cmap.costs.shape[-1]
    x, y = path_in_window(plan, cmap) if path_xy is None else path_xy  # [B, L] cells
    lo, hi = margin_cells, size - margin_cells
    inside = (x >= lo) & (x <= hi) & (y >= lo) & (y <= hi)
    idx = torch.arange(plan.points.shape[1], device=inside.device)[None]
    ok = (inside | (idx < plan.progress[:, None])) & (idx < plan.lengths[:, None])
    last = ok.long().cumprod(1).sum(1) - 1  # end of the leading run of points inside
    last = torch.maximum(last, plan.progress)
    if free:
        col = x.floor().long().clamp(0, size - 1)
        row = y.floor().long().clamp(0, size - 1)
        cost = cmap.costs.flatten(1).gather(1, row * size + col)
        cand = (
            inside & (cost < INSCRIBED) & (idx >= plan.progress[:, None]) & (idx <= last[:, None])
        )
        best = torch.where(cand, idx, -1).amax(1)
        if reachable is not None:
            ahead = (idx >= plan.progress[:, None]) & (idx <= best[:, None])
            blocked = (ahead & inside & (cost >= INSCRIBED)).any(1) & (best >= 0)
            if bool(blocked.any()):
                reach = reachable(blocked).flatten(1).gather(1, row * size + col)
                near = torch.where(cand & reach, idx, -1).amax(1)
                best = torch.where(blocked & (near >= 0), near, best)
        last = torch.where(best >= 0, best, last)
    return plan.points[torch.arange(plan.points.shape[0], device=last.device), last]
