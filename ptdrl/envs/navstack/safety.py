"""Batched safety layer between the local planner and the base: stop and slow-down zones around
the commanded arc, checked against the raw lidar points.

This is the pattern of nav2's ``collision_monitor`` (``stop`` / ``slowdown`` polygons, here
discs swept along the commanded trajectory for a given time, as its ``approach`` mode, checked
against raw sensor points rather than a cost-map) and of the move_base-era speed limiters that
sat between ``cmd_vel`` and the base. TorchRL and torch have no such thing, and the layer must
run batched over the environments on the simulator's device, so it is written here.

Per env, in the robot frame (robot at the origin facing +x), the command's unicycle arc is
sampled at ``t_k = k * slow_time / time_samples``, ``k = 1..time_samples``. A scan point counts
for a pose if it lies within ``robot_radius + margin`` of the pose's centre AND closer to it than
to the current pose: the motion brings the robot nearer to it (a point beside or behind a robot
that drives away, or any point while the robot only turns in place, never counts: a circular
robot turning in place cannot hit anything).

* stop zone: a point counts with ``stop_margin`` for a pose with ``t_k <= stop_time``: ``v = 0``
  and ``w`` unchanged (turning in place is collision-free; the planner may turn away);
* slow-down zone: else a point counts with ``slow_margin`` for any sampled pose: the twist is
  scaled by ``slow_ratio`` (the same arc, slower);
* free: else the command is unchanged.

``ignore_static_map``: scan points within ``static_tolerance`` of a wall of the static map are
left out (the caller passes them as ``ignored``): the monitor then guards against what the map
does not explain, people and unmapped things, as nav2's collision monitor does when fed a source
filtered of the map. Walls are the planner's business: its cost-map keeps it off them, and a
monitor that sees them stops the robot in every door it passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch
from torch import Tensor

ZONE_FREE = 0
ZONE_SLOW = 1
ZONE_STOP = 2


@dataclass(frozen=True)
class SafetyConfig:
    """Collision-monitor parameters; defaults live in ``conf/safety/``."""

    enabled: bool  # False: the commands pass through unchanged
    stop_margin: float  # m beyond the robot's radius: the stop zone's disc
    slow_margin: float  # m beyond the robot's radius: the slow-down zone's disc (>= stop_margin)
    stop_time: float  # s of the commanded arc checked for the stop zone
    slow_time: float  # s of the commanded arc checked for the slow-down zone (>= stop_time)
    slow_ratio: float  # in (0, 1]: the commanded twist is scaled by this in the slow-down zone
    time_samples: int  # poses sampled along the arc over slow_time (>= 1)
    ignore_static_map: bool  # leave out scan points that the static map explains (walls)
    static_tolerance: float  # m: a point this close to a static wall is explained by it

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"safety.{name} = {getattr(self, name)!r}: must be {allowed}")

        for name in ("enabled", "ignore_static_map"):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, "true or false")
        if isinstance(self.time_samples, bool) or not isinstance(self.time_samples, int):
            raise bad("time_samples", "an integer >= 1")
        for f in fields(self):
            value = getattr(self, f.name)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            flag = f.name in ("enabled", "ignore_static_map")
            if not flag and not (number and math.isfinite(value)):
                raise bad(f.name, "a finite number")
        if self.stop_margin < 0:
            raise bad("stop_margin", ">= 0 (m)")
        if self.slow_margin < self.stop_margin:
            raise bad("slow_margin", f">= safety.stop_margin = {self.stop_margin} (m)")
        if self.stop_time <= 0:
            raise bad("stop_time", "> 0 (s)")
        if self.slow_time <= 0:
            raise bad("slow_time", "> 0 (s)")
        if self.slow_time < self.stop_time:
            raise bad("slow_time", f">= safety.stop_time = {self.stop_time} (s)")
        if not 0 < self.slow_ratio <= 1:
            raise bad("slow_ratio", "in (0, 1]")
        if self.time_samples < 1:
            raise bad("time_samples", ">= 1")
        if self.static_tolerance < 0:
            raise bad("static_tolerance", ">= 0 (m)")
        if self.num_stop_samples < 1:
            raise bad(
                "time_samples",
                f">= safety.slow_time / safety.stop_time = {self.slow_time / self.stop_time:g}, "
                "else no sampled pose falls within stop_time and the stop zone never triggers",
            )

    @property
    def num_stop_samples(self) -> int:
        """How many of the sampled poses (the first ones) have ``t_k <= stop_time``."""
        # the tolerance keeps t_k == stop_time in despite rounding (0.5 * 15 / 1.5 and the like)
        k = math.floor(self.stop_time * self.time_samples / self.slow_time * (1 + 1e-9))
        return min(k, self.time_samples)


def arc_poses(v: Tensor, w: Tensor, t: Tensor) -> Tensor:
    """``[B, K, 2]`` positions (m) at times ``t [K]`` (s) of the unicycle arcs ``v, w [B]``
    (m/s, rad/s) from the origin facing +x; exact and NaN-free as ``w -> 0`` (straight line)."""
    vt = v[:, None] * t  # [B, K], m along the arc
    theta = w[:, None] * t  # [B, K], rad turned
    # x = v/w sin(wt) = vt sinc(wt), y = v/w (1 - cos wt) = vt sin(wt/2) sinc(wt/2)
    # (torch.sinc(x) = sin(pi x) / (pi x), 1 at 0)
    x = vt * torch.sinc(theta / math.pi)
    y = vt * torch.sin(theta / 2) * torch.sinc(theta / (2 * math.pi))
    return torch.stack((x, y), dim=-1)


def limit_speed(
    cfg: SafetyConfig,
    cmd_v: Tensor,
    cmd_w: Tensor,
    ranges: Tensor,
    beam_angles: Tensor,
    max_range: float,
    robot_radius: float,
    ignored: Tensor | None = None,
) -> tuple[Tensor, Tensor, Tensor]:
    """Apply the stop and slow-down zones to the commanded twists.

    ``cmd_v, cmd_w [B]`` (m/s, rad/s); ``ranges [B, N]`` lidar ranges (m) along ``beam_angles
    [N]`` (rad, robot frame: 0 ahead, counter-clockwise); rays ``>= max_range`` (m), or not
    finite, are no return and ignored; ``robot_radius`` (m); ``ignored [B, N]`` bool: points
    left out too (those the static map explains, see the module docstring). Returns ``(v, w, zone)``: ``v, w
    [B]`` the limited twist and ``zone [B]`` int8 (``ZONE_FREE``, ``ZONE_SLOW``,
    ``ZONE_STOP``). Disabled: the inputs themselves and zeros.
    """
    if not cfg.enabled:
        return cmd_v, cmd_w, torch.zeros(cmd_v.shape, dtype=torch.int8, device=cmd_v.device)
    dtype, device = cmd_v.dtype, cmd_v.device
    k = torch.arange(1, cfg.time_samples + 1, dtype=torch.float64, device=device)
    t = (k * (cfg.slow_time / cfg.time_samples)).to(dtype)  # [K], s
    poses = arc_poses(cmd_v, cmd_w.to(dtype), t)  # [B, K, 2]

    ranges = ranges.to(dtype)
    hit = torch.isfinite(ranges) & (ranges < max_range)  # [B, N]
    if ignored is not None:
        hit = hit & ~ignored
    r = torch.where(hit, ranges, torch.zeros((), dtype=dtype, device=device))
    angles = beam_angles.to(device=device, dtype=dtype)
    points = torch.stack((r * torch.cos(angles), r * torch.sin(angles)), dim=-1)  # [B, N, 2]

    diff = points[:, None, :, :] - poses[:, :, None, :]  # [B, K, N, 2]
    dist2 = (diff * diff).sum(-1)  # [B, K, N], m²: point to pose
    # nearer to the pose than to the origin: |p - q|² < |p|²  <=>  q · (2p - q) > 0, exactly 0
    # (never counts) for a pose still at the origin
    approach = (poses[:, :, None, :] * (2 * points[:, None, :, :] - poses[:, :, None, :])).sum(-1)
    counts = hit[:, None, :] & (approach > 0)  # [B, K, N]

    stop_radius2 = (robot_radius + cfg.stop_margin) ** 2
    slow_radius2 = (robot_radius + cfg.slow_margin) ** 2
    n_stop = cfg.num_stop_samples
    stop = (counts[:, :n_stop] & (dist2[:, :n_stop] < stop_radius2)).flatten(1).any(1)  # [B]
    slow = (counts & (dist2 < slow_radius2)).flatten(1).any(1) & ~stop  # [B]

    ratio = torch.where(slow, cfg.slow_ratio, 1.0).to(dtype)
    v = torch.where(stop, torch.zeros_like(cmd_v), cmd_v * ratio)
    w = cmd_w * ratio  # unchanged in the stop zone
    zone = torch.full(cmd_v.shape, ZONE_FREE, dtype=torch.int8, device=device)
    zone = zone.masked_fill(slow, ZONE_SLOW).masked_fill(stop, ZONE_STOP)
    return v, w, zone
