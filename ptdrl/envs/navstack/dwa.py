"""DWA local planner with ROS ``dwa_local_planner`` semantics, batched over environments AND
trajectory samples, each environment with its own parameter set.

Per control step and env:

1. velocity samples inside the dynamic window ``v ± acc_lim * sim_period`` clipped to the set's
   limits: ``vx_samples`` evenly spaced linear and ``vtheta_samples`` angular velocities (plus 0
   when the angular window straddles it, as ROS's ``VelocityIterator``); samples that neither
   translate by ``min_vel_trans`` nor rotate by ``min_vel_theta`` are dropped;
2. constant-twist rollouts over ``sim_time`` (exact arcs), points at most ``sim_granularity`` m /
   ``angular_sim_granularity`` rad apart;
3. cost ``res * (path_distance_bias * path_cells + goal_distance_bias * goal_cells) +
   occdist_scale * max_cell_cost`` (DESIGN.md; ROS's ``DWAPlanner::reconfigure`` also multiplies
   occdist_scale by the resolution, config ``occdist_scale_by_resolution``, which makes the
   obstacle term negligible and the robot hug walls), where path/goal cells are 4-connected
   wavefront distances on the local cost-map seeded at the global path and the local goal, taken
   at the trajectory's end point. A trajectory
   touching a cell >= 253 (inscribed) or ending where the wavefront does not reach is rejected,
   except, for a robot already inside the inscribed zone, rollouts that leave it without touching
   an obstacle cell (254) or getting closer to one — otherwise a person stepping close would
   freeze the robot for good;
4. the cheapest trajectory wins (first sample on ties, ROS order: vx outer, vtheta inner); if none
   is valid the ROS-like recovery rotates in place for ``recovery_rotate_steps`` control steps,
   then stops, and the env's planner-failure counter grows.

Samples differ in number per env: all valid (env, sample) pairs are laid out flat (ragged
batching: no padding to the largest set, no loop over envs) and reduced per env by scatter.
As in ROS, a rollout that leaves the rolling window is rejected: with the 3 m window and
sim_time 1.7 s this caps straight driving at about 0.85 m/s whatever ``max_vel_x`` says (a
larger ``costmap.size_cells`` lifts the cap).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch

from ptdrl.envs.compiling import compile_once
from ptdrl.envs.lookup import take, take_rows
from ptdrl.envs.navstack.costmap import INSCRIBED, LETHAL, LocalCostmap, mark_cells
from ptdrl.envs.navstack.wavefront import UNREACHABLE, wavefront
from ptdrl.params import (
    GOAL_DISTANCE_BIAS,
    MAX_VEL_THETA,
    MAX_VEL_X,
    OCCDIST_SCALE,
    PATH_DISTANCE_BIAS,
    VTHETA_SAMPLES,
    VX_SAMPLES,
)


@dataclass(frozen=True)
class DWAConfig:
    """DWA parameters that are not part of a parameter set; defaults in ``conf/dwa/``."""

    sim_time: float  # s, rollout horizon (ROS 1.7)
    sim_period: float  # s, control period used for the dynamic window (10 Hz: 0.1)
    sim_granularity: float  # m, max distance between rollout points
    angular_sim_granularity: float  # rad, max rotation between rollout points
    acc_lim_x: float  # m/s²
    acc_lim_theta: float  # rad/s²
    min_vel_x: float  # m/s, lowest linear velocity sample (0: no reversing)
    min_vel_trans: float  # m/s, a sample must translate at least this ...
    min_vel_theta: float  # rad/s, ... or rotate at least this
    occdist_scale_by_resolution: bool  # ROS also multiplies occdist_scale by the resolution
    recovery_rotate_vel: float  # rad/s, in-place rotation when no trajectory is valid
    recovery_rotate_steps: int  # control steps of rotation before the recovery stops the robot
    wavefront_rounds: int  # sweep rounds of the wavefront (exact for paths with 2r - 1 turns)
    local_goal: str  # path (ROS) | free | reachable: where the local goal backs off to
    # (global_planner.local_goal)

    def __post_init__(self) -> None:
        if self.sim_time <= 0 or self.sim_granularity <= 0 or self.angular_sim_granularity <= 0:
            raise ValueError(f"dwa: sim_time and granularities must be positive, got {self}")
        if self.local_goal not in LOCAL_GOALS:
            raise ValueError(
                f"dwa.local_goal must be one of {LOCAL_GOALS}, got {self.local_goal!r}"
            )


# dwa.local_goal: ROS's last path point in the window, the furthest free one, or the furthest
# one the robot can reach on the cost-map (global_planner.local_goal).
LOCAL_GOALS = ("path", "free", "reachable")


@dataclass
class DWAResult:
    """One planning step. ``cmd_v, cmd_w [B]`` (m/s, rad/s); ``valid [B]`` False where no
    trajectory was valid (recovery in force); ``cost [B]`` the chosen rollout's cost (inf if
    none); ``num_samples [B]`` samples scored; ``fail_streak [B]`` consecutive failed steps;
    ``pos [B, 2]``, ``heading [B]`` the pose planned from and ``times [B, T+1]`` (s) each env's
    rollout time points, for :attr:`trajectory`."""

    cmd_v: torch.Tensor
    cmd_w: torch.Tensor
    valid: torch.Tensor
    cost: torch.Tensor
    num_samples: torch.Tensor
    fail_streak: torch.Tensor
    pos: torch.Tensor
    heading: torch.Tensor
    times: torch.Tensor

    @functools.cached_property
    def trajectory(self) -> torch.Tensor:
        """``[B, T+1, 2]`` world points of the chosen rollout (the recovery's rotation: the
        robot's position). Computed on first use (the renderer's): the planner does not need it."""
        w = torch.where(self.valid, self.cmd_w, 0.0)
        traj = arc_points(self.pos, self.heading, self.cmd_v, w, self.times)
        return torch.where(self.valid[:, None, None], traj, self.pos[:, None])


def velocity_samples(
    lo: torch.Tensor,
    hi: torch.Tensor,
    count: torch.Tensor,
    with_zero: bool,
    columns: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """ROS ``VelocityIterator`` per env: ``count`` evenly spaced values from ``lo`` to ``hi``
    (both included; one value if ``lo == hi``), plus 0 if ``with_zero`` and the range straddles
    0. Returns ``(values [B, C], valid [B, C])`` with ``C = columns``, by default (a host sync)
    ``max(count) + 1``."""
    b = lo.shape[0]
    c = int(count.max().item()) + 1 if columns is None else columns
    n = torch.where(hi > lo, count.clamp_min(2), torch.ones_like(count))
    i = torch.arange(c, device=lo.device, dtype=lo.dtype)[None].expand(b, c)
    step = (hi - lo) / (n - 1).clamp_min(1).to(lo.dtype)
    values = lo[:, None] + i * step[:, None]
    valid = i < n[:, None]
    values = torch.where(i == (n - 1)[:, None], hi[:, None], values)  # exact upper bound
    if with_zero:
        has_zero = (values.abs() < 1e-9) & valid
        straddle = (lo < 0) & (hi > 0) & ~has_zero.any(1)
        slot = torch.full_like(n, c - 1)  # the spare column holds the inserted 0
        values = values.scatter(1, slot[:, None], torch.zeros_like(lo)[:, None])
        valid = valid.scatter(1, slot[:, None], straddle[:, None] | valid.gather(1, slot[:, None]))
    return values, valid


def sample_grid(
    cfg: DWAConfig, v: torch.Tensor, w: torch.Tensor, params: torch.Tensor, cv: int, cw: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The velocity samples of each env's dynamic window around its measured ``v, w [B]``
    (m/s, rad/s) with its parameter set ``params [B, 8]``: linear ``vx [B, Cv]``, angular
    ``vt [B, Cw]`` (:func:`velocity_samples`, ``Cv, Cw`` at least the largest counts + 1) and
    which pairs are samples, ``ok [B, Cv * Cw]`` (vx-major): both values valid, and the pair
    translates by ``min_vel_trans`` or rotates by ``min_vel_theta``."""
    dv, dw = cfg.acc_lim_x * cfg.sim_period, cfg.acc_lim_theta * cfg.sim_period
    max_v, max_w = params[:, MAX_VEL_X], params[:, MAX_VEL_THETA]
    v_hi = torch.minimum(max_v, v + dv)
    v_lo = torch.maximum(torch.full_like(v, cfg.min_vel_x), v - dv).clamp(max=v_hi)
    w_hi = torch.minimum(max_w, w + dw)
    w_lo = torch.maximum(-max_w, w - dw).clamp(max=w_hi)
    vx, vx_ok = velocity_samples(v_lo, v_hi, params[:, VX_SAMPLES].long(), False, cv)
    vt, vt_ok = velocity_samples(w_lo, w_hi, params[:, VTHETA_SAMPLES].long(), True, cw)
    eps = 1e-4
    moves = (vx.abs()[:, :, None] + eps >= cfg.min_vel_trans) | (
        vt.abs()[:, None, :] + eps >= cfg.min_vel_theta
    )
    ok = vx_ok[:, :, None] & vt_ok[:, None, :] & moves
    return vx, vt, ok.reshape(v.shape[0], -1)


def rollout_times(
    cfg: DWAConfig, sv: torch.Tensor, sw: torch.Tensor, env: torch.Tensor, b: int
) -> torch.Tensor:
    """Each env's rollout time points ``[B, T+1]`` (s) for its velocity samples ``sv, sw [M]``
    (m/s, rad/s) of envs ``env [M]``: as ROS's trajectory generator, ``n = ceil(max(|v| sim_time
    / sim_granularity, |w| sim_time / angular_sim_granularity))`` steps, here with the env's
    fastest sample (ROS counts per sample: one grid per env keeps the offsets shared per
    (env, w), and every sample's points stay at most a granularity apart). ``T`` is the batch's
    largest ``n``; an env with fewer steps repeats its last point (``sim_time``), which changes no
    cell test. Per env, so that no env's rollouts depend on which other envs share its batch."""
    per_sample = torch.maximum(
        (sv.double().abs() * (cfg.sim_time / cfg.sim_granularity)).ceil(),
        (sw.double().abs() * (cfg.sim_time / cfg.angular_sim_granularity)).ceil(),
    )
    n = torch.ones(b, dtype=torch.float64, device=sv.device)
    n = n.scatter_reduce(0, env, per_sample, "amax")  # [B] >= 1 (an env without samples: 1)
    steps = int(n.max())
    k = torch.arange(steps + 1, dtype=torch.float64, device=sv.device)
    return (cfg.sim_time * torch.minimum(k[None], n[:, None]) / n[:, None]).float()


class DWAPlanner:
    """Batched DWA (see the module docstring). Stateless but for the recovery's failure streaks."""

    def __init__(self, cfg: DWAConfig, compile: bool = False) -> None:
        """``cfg``: the planner's fixed parameters; ``compile``: ``torch.compile`` the rollouts'
        offsets and cell lookups (equal to eager up to float rounding)."""
        self.cfg = cfg
        # (Dynamic shapes: the sample and rollout counts change from step to step.)
        self._unit_offsets = compile_once(unit_offsets, True) if compile else unit_offsets
        self._rollout_cells = compile_once(rollout_cells, True) if compile else rollout_cells

    def plan(
        self,
        cmap: LocalCostmap,
        pos: torch.Tensor,
        heading: torch.Tensor,
        v: torch.Tensor,
        w: torch.Tensor,
        path_points: torch.Tensor,
        path_valid: torch.Tensor,
        goal: torch.Tensor,
        params: torch.Tensor,
        fail_streak: torch.Tensor,
        path_xy: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> DWAResult:
        """Choose ``(v, ω)`` for every env.

        ``pos [B, 2]`` m, ``heading [B]`` rad, measured ``v, w [B]``; ``path_points [B, L, 2]``
        with ``path_valid [B, L]`` the global-path points to seed the path wavefront; ``goal [B, 2]``
        the local goal; ``params [B, 8]`` each env's parameter set (``ptdrl.params`` order);
        ``fail_streak [B]`` consecutive failed steps so far (int); ``path_xy``: ``path_points``
        already in window cells (``cmap.world_to_window_xy``), if the caller has them.
        """
        cfg = self.cfg
        b, s = cmap.costs.shape[0], cmap.costs.shape[-1]
        dev = pos.device
        # 1. Wavefronts (path and goal fields stacked in one batch).
        traversable = cmap.costs < INSCRIBED
        if path_xy is None:
            path_xy = cmap.world_to_window_xy(path_points[..., 0], path_points[..., 1])
        path_seed = mark_cells(*path_xy, path_valid, s)
        goal_seed = mark_cells(
            *cmap.world_to_window_xy(goal[:, :1], goal[:, 1:]),
            torch.ones(b, 1, dtype=torch.bool, device=dev),
            s,
        )
        path_dist, goal_dist = wavefront(
            traversable, torch.stack([path_seed, goal_seed]), cfg.wavefront_rounds
        )

        # 2. Velocity samples in the dynamic window, laid out flat over (env, sample).
        cv, cw = (int(n) + 1 for n in params[:, [VX_SAMPLES, VTHETA_SAMPLES]].amax(0).tolist())
        vx, vt, ok = sample_grid(cfg, v, w, params, cv, cw)
        env, sample = ok.nonzero(as_tuple=True)  # ragged: [M] pairs, vx-major per env
        sv = take(vx, env * cv + sample // cw)
        sw = take(vt, env * cw + sample % cw)
        num_samples = ok.sum(1)

        # 3. Rollouts: exact constant-twist arcs, points from now to sim_time.
        t = rollout_times(cfg, sv, sw, env, b)  # [B, T+1]
        # Rollouts in the window frame, in cells. A point of the arc (v, w) is
        # start + v * (F(w, t), G(w, t)) rotated into the window: the rotated unit-speed offsets
        # depend on the env and w only (t is per env), so they are computed per (env, w sample)
        # [B, Cw, T+1] and gathered per (env, sample) (M >> B * Cw), then scaled by v.
        start = cmap.world_to_window(pos[:, None])[:, 0]  # [B, 2]
        unit_col, unit_row = self._unit_offsets(vt, t, heading - cmap.yaw, cmap.resolution)
        arc = env * cw + sample % cw
        flat, inside, obstacle, escape = self._rollout_cells(
            unit_col, unit_row, arc, sv, env, start, cmap.costs, s
        )
        # An escape must never get closer to the obstacles than it starts. Between two rollout
        # points (at most sim_granularity apart) the distance to an obstacle cell centre can dip
        # by half the spacing, and a point lies up to sqrt(2)/2 cells from its cell's centre:
        # staying this far at the points keeps the whole arc off lethal cells.
        if cmap.distance_sq is not None:
            cand = escape.nonzero().squeeze(1)  # few: only robots inside the inscribed zone
            d_sq = take(cmap.distance_sq, flat[:, cand])
            safe = (math.sqrt(2) + 0.5 * cfg.sim_granularity / cmap.resolution) ** 2
            nearest = d_sq[1:].amin(0)
            escape[cand] = (nearest >= d_sq[0]) & (nearest >= safe)
        end = flat[-1]
        path_cells = take(path_dist, end).float()
        goal_cells = take(goal_dist, end).float()
        res = cmap.resolution
        occ_scale = res if cfg.occdist_scale_by_resolution else 1.0
        p = take_rows(params, env)
        total = (
            res * (p[:, PATH_DISTANCE_BIAS] * path_cells + p[:, GOAL_DISTANCE_BIAS] * goal_cells)
            + occ_scale * p[:, OCCDIST_SCALE] * obstacle.float()
        )
        valid = inside & ((obstacle < INSCRIBED) | escape)
        valid &= (path_cells < UNREACHABLE) & (goal_cells < UNREACHABLE)
        total = torch.where(valid, total, torch.inf)

        # 4. Best per env (first sample on ties), recovery where none is valid.
        best_cost = torch.full((b,), torch.inf, device=dev).scatter_reduce(0, env, total, "amin")
        is_best = (total == best_cost.index_select(0, env)) & valid
        big = torch.full((b,), sv.numel(), device=dev, dtype=torch.long)
        order = torch.arange(sv.numel(), device=dev)
        best = big.scatter_reduce(0, env[is_best], order[is_best], "amin")
        found = best < sv.numel()
        pick = best.clamp(max=max(sv.numel() - 1, 0))
        streak = torch.where(found, 0, fail_streak + 1)
        rotate = ~found & (streak <= cfg.recovery_rotate_steps)
        cmd_v = torch.where(found, sv[pick] if sv.numel() else 0.0, 0.0)
        cmd_w = torch.where(
            found,
            sw[pick] if sv.numel() else 0.0,
            torch.where(rotate, cfg.recovery_rotate_vel, 0.0),
        )
        return DWAResult(cmd_v, cmd_w, found, best_cost, num_samples, streak, pos, heading, times=t)


def unit_offsets(
    omega: torch.Tensor, t: torch.Tensor, heading: torch.Tensor, resolution: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit-speed arc offsets in window cells: column and row offsets ``[T+1, B * Cw]`` (cells
    per m/s) after each env's times ``t [B, T+1]`` (s) of the arcs at angular velocities
    ``omega [B, Cw]`` (rad/s), for robots at ``heading [B]`` (rad, relative to the window's axes;
    cells of ``resolution`` m). Time-major: reductions over time are then elementwise across
    rows, ~20x cheaper on CPU than reducing the short last dim of ``[M, T+1]``."""
    b, cw = omega.shape
    times = t[:, None].expand(b, cw, t.shape[-1]).reshape(b * cw, -1)
    fwd, side = _arc_offsets(torch.ones_like(omega).reshape(-1), omega.reshape(-1), times)
    fwd, side = fwd.reshape(b, cw, -1), side.reshape(b, cw, -1)
    c = (heading.cos() / resolution)[:, None, None]
    sn = (heading.sin() / resolution)[:, None, None]
    unit_col = (c * fwd - sn * side).reshape(b * cw, -1).T.contiguous()
    unit_row = (sn * fwd + c * side).reshape(b * cw, -1).T.contiguous()
    return unit_col, unit_row


def reachable_from(
    cmap: LocalCostmap,
    pos: torch.Tensor,
    radius_cells: int,
    rounds: int,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """``[B, S, S]`` bool: the cost-map cells below the inscribed cost that the wavefront (with
    ``rounds`` sweep rounds, as the DWA's) reaches from the robots at ``pos [B, 2]`` (m). It is
    seeded on the free cells within ``radius_cells`` of the robot's cell, so a robot standing in
    a person's inscribed zone reaches what it could escape to. ``mask [B]``: only these envs
    (the others' rows are all True)."""
    b, s = cmap.costs.shape[0], cmap.costs.shape[-1]
    rows = torch.arange(b, device=pos.device) if mask is None else mask.nonzero().squeeze(1)
    if rows.numel() == 0:
        return torch.ones_like(cmap.costs, dtype=torch.bool)
    traversable = cmap.costs.index_select(0, rows) < INSCRIBED
    centre = cmap.world_to_window(pos[:, None])[:, 0].floor().index_select(0, rows)  # (col, row)
    k = torch.arange(s, device=pos.device, dtype=centre.dtype)
    dc = k[None, None, :] - centre[:, 0, None, None]
    dr = k[None, :, None] - centre[:, 1, None, None]
    seeds = dc * dc + dr * dr <= radius_cells * radius_cells  # [b', S, S]
    reached = wavefront(traversable, seeds[None], rounds)[0] < UNREACHABLE
    if mask is None:
        return reached
    out = torch.ones_like(cmap.costs, dtype=torch.bool)
    out[rows] = reached
    return out


def rollout_cells(
    unit_col: torch.Tensor,
    unit_row: torch.Tensor,
    arc: torch.Tensor,
    speed: torch.Tensor,
    env: torch.Tensor,
    start: torch.Tensor,
    costs: torch.Tensor,
    s: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Window cells of the rollouts and their costs. Sample ``m`` drives the arc ``arc[m]`` of
    the unit-speed offsets ``unit_col, unit_row [T+1, A]`` (cells per m/s, window frame) at
    ``speed[m]`` (m/s) from ``start[env[m]]`` (``[B, 2]`` window cells, (col, row)). Returns the
    flat cell indices ``[T+1, M]`` int32 into ``costs [B, S, S]`` (clamped into the window), which
    samples stay ``inside [M]`` the window, their highest cell cost ``obstacle [M]`` (uint8) and
    which are escapes ``[M]`` (see below)."""
    start_col, start_row = take_rows(start, env).unbind(1)
    col = torch.addcmul(start_col, unit_col.index_select(1, arc), speed).floor_()  # [T+1, M]
    row = torch.addcmul(start_row, unit_row.index_select(1, arc), speed).floor_()
    inside = (col.amin(0) >= 0) & (col.amax(0) < s) & (row.amin(0) >= 0) & (row.amax(0) < s)
    # int32 cell indices (half the memory traffic of int64 in the gathers below); the float
    # products are exact integers.
    flat = row.clamp_(0, s - 1).mul_(s).add_(col.clamp_(0, s - 1)).int()
    flat.add_((env * (s * s)).int())  # [T+1, M] into costs [B * S * S]
    cell_costs = take(costs, flat)  # [T+1, M] uint8
    # The current pose (point 0) is not scored: it is the same for every sample, and a robot
    # whose own cell became inscribed (a person stepped close) could otherwise never leave.
    obstacle = cell_costs[1:].amax(0)
    # A robot already in the inscribed zone (a person stepped close, a door jamb) may take a
    # rollout that ends outside it without touching an obstacle cell: the escape.
    escape = (cell_costs[0] >= INSCRIBED) & (cell_costs[-1] < INSCRIBED) & (obstacle < LETHAL)
    return flat, inside, obstacle, escape


def _arc_offsets(
    v: torch.Tensor, w: torch.Tensor, t: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward and left offsets (m) ``[M, T]`` after times ``t`` (s; ``[T]`` shared, or ``[M, T]``)
    at constant twists ``v, w [M]``."""
    # sin(wt) / w = t sinc(wt / pi) and (1 - cos(wt)) / w = t (wt / 2) sinc(wt / 2pi)^2 hold for
    # w = 0 too (straight lines), so no branch is needed (torch.sinc(x) = sin(pi x) / (pi x)).
    t = t if t.dim() == 2 else t[None]
    wt = w[:, None] * t
    vt = v[:, None] * t
    fwd = vt * torch.sinc(wt / math.pi)
    side = vt * (0.5 * wt) * torch.sinc(wt / (2 * math.pi)).square()
    return fwd, side


def arc_points(
    pos: torch.Tensor, heading: torch.Tensor, v: torch.Tensor, w: torch.Tensor, t: torch.Tensor
) -> torch.Tensor:
    """World points ``[M, T, 2]`` of constant twists ``v, w [M]`` from ``pos [M, 2]``, ``heading [M]``
    at times ``t`` (s; ``[T]`` shared, or ``[M, T]``)."""
    fwd, side = _arc_offsets(v, w, t)
    c, s = heading.cos()[:, None], heading.sin()[:, None]
    return torch.stack([pos[:, :1] + c * fwd - s * side, pos[:, 1:] + s * fwd + c * side], -1)
