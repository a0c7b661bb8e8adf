"""Batched 2D lidar: exact ray casts against the static grid and the humans' disks.

Static map: a hybrid of sphere tracing and grid traversal. Far from walls a ray jumps by a
conservative lower bound of the distance to the nearest occupied cell (from the map's distance
field); near walls it steps cell boundary by cell boundary (Amanatides & Woo), so it can never
skip a cell: one-cell walls stop every ray, and the hit range is the exact entry point into the
first occupied cell. Humans: analytic ray-circle intersection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ptdrl.envs.compiling import compile_once
from ptdrl.envs.lookup import take
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.replicas import draw_replicated

SPHERE_ITERS = 12  # default sphere-tracing steps of a ray cast (speed only; conf/lidar/)


@dataclass(frozen=True)
class LidarConfig:
    """Scanner parameters; defaults (TurtleBot3 LDS-like) live in ``conf/lidar/``."""

    num_beams: int
    max_range: float  # m; beams without a hit report max_range
    angle_min: float  # rad, first beam relative to the heading
    noise_std: float  # m, Gaussian range noise on hits (0 = exact)
    sphere_iters: int = SPHERE_ITERS  # sphere-tracing steps before the exact traversal

    def __post_init__(self) -> None:
        if self.num_beams < 1 or self.max_range <= 0 or self.sphere_iters < 0:
            raise ValueError(
                f"lidar: need num_beams >= 1, max_range > 0 and sphere_iters >= 0, got {self}"
            )

    def beam_angles(self, device: torch.device | str = "cpu") -> torch.Tensor:
        """``[N]`` beam angles (rad) relative to the robot heading, counter-clockwise."""
        return self.angle_min + torch.arange(self.num_beams, device=device) * (
            2 * math.pi / self.num_beams
        )


_LAST_CHUNK_BUDGET = 1 << 15  # (ray, crossing) pairs of a final chunk that finishes every ray


def raycast_static(
    occ_map: OccupancyMap,
    origins: torch.Tensor,
    directions: torch.Tensor,
    max_range: float,
    sphere_iters: int = SPHERE_ITERS,
    chunk: int = 16,
    compiled: bool = False,
) -> torch.Tensor:
    """Range (m) ``[R]`` to the first occupied cell along each ray, capped at ``max_range``.

    ``origins``/``directions``: ``[R, 2]`` world points (m) and unit vectors. A ray whose origin
    lies in an occupied cell returns 0; outside the map counts as occupied.

    Phase 1 (``sphere_iters`` sphere-tracing steps) jumps each ray forward by a lower bound of
    its distance to any occupied cell: ``EDT(cell centre) - sqrt(2) * res``. Phase 2 is a grid
    traversal (Amanatides & Woo) from there that visits every cell the ray enters, up to ``chunk``
    boundary crossings per iteration, until every ray has hit or passed ``max_range``; finished
    rays are dropped so the work shrinks. Everything runs in grid units on a map padded with a
    ring of occupied cells.
    """
    res = occ_map.resolution
    h, w = occ_map.shape
    occ, safe = occ_map.ray_tables
    t_end = max_range / res
    trace, start, chunk_fn = _sphere_trace, _traversal_start, _traverse_chunk
    if compiled:  # (the chunks change shape from call to call)
        trace, start = compile_once(trace, False), compile_once(start, False)
        chunk_fn = compile_once(chunk_fn, True)
    u0, v0, t = trace(safe, origins, directions, occ_map.origin, res, (h, w), t_end, sphere_iters)
    out, active, rays = start(occ, u0, v0, t, directions, (h, w), t_end)
    keep = active.nonzero().squeeze(-1)
    rays = rays.index_select(1, keep)
    idx = keep
    it = 0
    while idx.numel() > 0:
        t_max_x, t_max_y, inv_x, inv_y = rays[2:6]
        # Most rays hit within a cell or two of where sphere tracing stopped: small chunks
        # first, doubled for the few rays that graze along walls; once those few could finish in
        # one chunk of at most ``_LAST_CHUNK_BUDGET`` crossings in all, they do.
        n_ev = min(2 << it, chunk)
        if idx.numel() * 2 * n_ev <= _LAST_CHUNK_BUDGET:  # (cheap test first: no sync)
            left = torch.maximum((t_end - t_max_x) / inv_x, (t_end - t_max_y) / inv_y)
            needed = int(left.max().clamp_min(0).ceil()) + 1  # crossings to the range end
            if idx.numel() * needed <= _LAST_CHUNK_BUDGET:
                n_ev = max(n_ev, needed)
        it += 1
        t_first, rays, more = chunk_fn(occ, rays, n_ev, (h, w), t_end)
        # Rays still in ``idx`` hold t_end in ``out``: a hit beyond the range leaves it there.
        out.index_copy_(0, idx, t_first)
        keep = more.nonzero().squeeze(-1)
        idx = idx[keep]
        rays = rays.index_select(1, keep)
    return (out * res).clamp_(max=max_range)


def _sphere_trace(
    safe: torch.Tensor,
    origins: torch.Tensor,
    directions: torch.Tensor,
    map_origin: tuple[float, float],
    res: float,
    shape: tuple[int, int],
    t_end: float,
    sphere_iters: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Phase 1 of :func:`raycast_static`: the rays' origins ``u0, v0 [R]`` on the padded grid
    (cells) and how far ``t [R]`` (cells) sphere tracing takes them (never into an occupied
    cell). Fixed shapes, pointwise but for the table lookups: one fused loop when compiled."""
    h, w = shape
    pw = w + 2  # padded width
    u0 = ((origins[:, 0] - map_origin[0]) / res + 1.0).clamp(0.0, w + 1.0)
    v0 = ((origins[:, 1] - map_origin[1]) / res + 1.0).clamp(0.0, h + 1.0)
    dx, dy = directions[:, 0], directions[:, 1]
    t = torch.zeros_like(u0)
    for _ in range(sphere_iters):
        u = torch.addcmul(u0, t, dx).clamp_(0.0, w + 1.0)
        v = torch.addcmul(v0, t, dy).clamp_(0.0, h + 1.0)
        t = t.add_(take(safe, v.int().mul_(pw).add_(u.int()))).clamp_(max=t_end)
    return u0, v0, t


def _traversal_start(
    occ: torch.Tensor,
    u0: torch.Tensor,
    v0: torch.Tensor,
    t: torch.Tensor,
    directions: torch.Tensor,
    shape: tuple[int, int],
    t_end: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Phase 2's start from the phase-1 points: ``out [R]`` (cells: ``t`` for rays that stopped
    on an occupied cell, else ``t_end``), ``active [R]`` (rays still to traverse) and the
    traversal state ``[8, R]``: column, row, ray t of the next column and row boundary, the
    inverse direction components and the step signs. (A compiled function of its own: fused
    with :func:`_sphere_trace`, inductor would recompute the chain of lookups per output.)"""
    h, w = shape
    pw = w + 2  # padded width
    dx, dy = directions[:, 0], directions[:, 1]
    u = torch.addcmul(u0, t, dx).clamp_(0.0, w + 1.0)
    v = torch.addcmul(v0, t, dy).clamp_(0.0, h + 1.0)
    col, row = u.floor(), v.floor()
    hit = take(occ, (row * pw + col).int())
    out = torch.where(hit, t, t_end)
    inv_x = 1.0 / dx.abs().clamp_min(1e-9)
    inv_y = 1.0 / dy.abs().clamp_min(1e-9)
    t_max_x = t + (col + (dx > 0).to(t.dtype) - u).abs() * inv_x  # ray t of the next column
    t_max_y = t + (row + (dy > 0).to(t.dtype) - v).abs() * inv_y  # ... and row boundary
    step_col = torch.where(dx > 0, 1.0, -1.0)
    step_row = torch.where(dy > 0, 1.0, -1.0)
    # Per-ray traversal state as one [8, R] tensor so that dropping finished rays is one gather.
    rays = torch.stack([col, row, t_max_x, t_max_y, inv_x, inv_y, step_col, step_row])
    return out, ~hit & (t < t_end), rays


def _traverse_chunk(
    occ: torch.Tensor, rays: torch.Tensor, n_ev: int, shape: tuple[int, int], t_end: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The next ``n_ev`` boundary crossings of the rays in traversal state ``rays [8, R]`` (see
    :func:`_traversal_start`). Returns the first hit ``[R]`` (cells, capped at ``t_end``; ``t_end``
    if none), the state after the crossings and which rays go on (no hit, range not reached)."""
    h, w = shape
    pw = w + 2
    col, row, t_max_x, t_max_y, inv_x, inv_y, step_col, step_row = rays
    k = torch.arange(n_ev, device=rays.device, dtype=rays.dtype)[:, None]
    # All crossings up to the horizon (the earlier of the last x and y crossing): x-crossing
    # i enters column col + (i+1)*step_col in the row reached after the y-crossings that
    # precede it (counted in closed form), and symmetrically for the y-crossings. Layout
    # [n_ev, R]: the reductions over crossings are then elementwise across rows (on CPU
    # much cheaper than reducing a short last dim).
    tx = torch.addcmul(t_max_x, k, inv_x)
    ty = torch.addcmul(t_max_y, k, inv_y)
    horizon = torch.minimum(tx[-1], ty[-1])
    y_before = ((tx - t_max_y) / inv_y).ceil_().clamp_(min=0)
    x_before = ((ty - t_max_x) / inv_x).ceil_().clamp_(min=0)
    t_first = torch.minimum(
        _first_hit(
            occ,
            torch.addcmul(col, k + 1, step_col),
            torch.addcmul(row, y_before, step_row),
            tx,
            horizon,
            pw,
            w,
            h,
        ),
        _first_hit(
            occ,
            torch.addcmul(col, x_before, step_col),
            torch.addcmul(row, k + 1, step_row),
            ty,
            horizon,
            pw,
            w,
            h,
        ),
    )
    n_x = (tx <= horizon).sum(0, dtype=rays.dtype)
    n_y = (ty <= horizon).sum(0, dtype=rays.dtype)
    after = torch.stack(
        [
            torch.addcmul(col, n_x, step_col),
            torch.addcmul(row, n_y, step_row),
            torch.addcmul(t_max_x, n_x, inv_x),
            torch.addcmul(t_max_y, n_y, inv_y),
            inv_x,
            inv_y,
            step_col,
            step_row,
        ]
    )
    return t_first.clamp(max=t_end), after, (t_first == torch.inf) & (horizon < t_end)


def _first_hit(
    occ: torch.Tensor,
    cols: torch.Tensor,
    rows: torch.Tensor,
    t_enter: torch.Tensor,
    horizon: torch.Tensor,
    pw: int,
    w: int,
    h: int,
) -> torch.Tensor:
    """Smallest entry distance ``[R]`` among the cells ``(rows, cols) [n, R]`` (float cell
    indices on the padded map) that are occupied and entered before ``horizon [R]``; inf if
    none."""
    flat = rows.clamp_(0, h + 1).mul_(pw).add_(cols.clamp_(0, w + 1)).int()
    hit = take(occ, flat) & (t_enter <= horizon)
    return torch.where(hit, t_enter, torch.inf).amin(0)


def raycast_disks(
    origins: torch.Tensor,
    angles: torch.Tensor,
    centres: torch.Tensor,
    radii: torch.Tensor,
    max_range: float,
) -> torch.Tensor:
    """Range (m) ``[B, N]`` to the nearest disk along each ray, ``max_range`` if none.

    ``origins [B, 2]``, ray ``angles [B, N]`` (rad, world frame), ``centres [B, H, 2]``, ``radii
    [B, H]``. A ray starting inside a disk returns 0. Only the (env, disk) pairs within range are
    intersected with the env's rays; their hits are reduced per env with a scatter-min.
    """
    b, n = angles.shape
    out = torch.full((b, n), max_range, device=origins.device, dtype=origins.dtype)
    if centres.shape[1] == 0:
        return out
    oc = centres - origins[:, None]  # [B, H, 2]
    dist = torch.hypot(oc[..., 0], oc[..., 1])
    env, disk = (dist < max_range + radii).nonzero(as_tuple=True)
    if env.numel() == 0:
        return out
    ang = angles[env]  # [P, N]
    ocx, ocy = oc[env, disk, 0][:, None], oc[env, disk, 1][:, None]
    r2 = (radii[env, disk] ** 2)[:, None]
    tca = ang.cos() * ocx + ang.sin() * ocy  # [P, N] distance to the closest approach
    oc2 = dist[env, disk][:, None] ** 2
    disc = r2 - (oc2 - tca * tca)
    t_hit = tca - disc.clamp_min(0).sqrt()
    t_hit = torch.where((disc >= 0) & (t_hit >= 0), t_hit, max_range)
    t_hit = torch.where(oc2 <= r2, 0.0, t_hit)
    return out.scatter_reduce_(0, env[:, None].expand(-1, n), t_hit.clamp(max=max_range), "amin")


def scan(
    cfg: LidarConfig,
    occ_map: OccupancyMap,
    pos: torch.Tensor,
    heading: torch.Tensor,
    humans: torch.Tensor,
    human_radius: torch.Tensor,
    generator: torch.Generator | None = None,
    side_rays: bool = False,
    compiled: bool = False,
    replicas: int = 1,
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """One 360° scan per env: ranges ``[B, N]`` (m) from ``pos [B, 2]`` at ``heading [B]``.

    Humans ``[B, H, 2]`` with radii ``[B, H]`` occlude the map. Noise (if any) is added to hits.
    With ``side_rays``, also returns the static free distance (m) ``[B, 2]`` to the left and the
    right of the heading (walls only, exact, capped at ``max_range``): two more rays per env in
    the same batch of ray casts, far cheaper than a cast of their own. ``compiled``: the casts'
    fixed-shape first phase runs under ``torch.compile`` (equal to eager up to float rounding).
    ``replicas``: the noise is drawn for one of that many copies of a batch and repeated
    (:mod:`ptdrl.envs.world.replicas`).
    """
    b = pos.shape[0]
    angles = heading[:, None] + cfg.beam_angles(pos.device)[None]  # [B, N]
    cast = torch.cat([angles, side_angles(heading)], 1) if side_rays else angles  # [B, N (+ 2)]
    k = cast.shape[1]
    static = raycast_static(
        occ_map,
        pos[:, None, :].expand(b, k, 2).reshape(-1, 2),
        torch.stack([cast.cos(), cast.sin()], -1).reshape(-1, 2),
        cfg.max_range,
        cfg.sphere_iters,
        compiled=compiled,
    ).reshape(b, k)
    beams = static[:, : cfg.num_beams]
    ranges = torch.minimum(beams, raycast_disks(pos, angles, humans, human_radius, cfg.max_range))
    if cfg.noise_std > 0:
        noise = cfg.noise_std * draw_replicated(
            lambda shape: torch.randn(shape, generator=generator, device=pos.device),
            ranges.shape,
            replicas,
        )
        ranges = torch.where(
            ranges < cfg.max_range, (ranges + noise).clamp(0, cfg.max_range), ranges
        )
    return (ranges, static[:, cfg.num_beams :]) if side_rays else ranges


def side_angles(heading: torch.Tensor) -> torch.Tensor:
    """World angles (rad) ``[B, 2]`` to the left and to the right of ``heading [B]``."""
    return torch.stack([heading + math.pi / 2, heading - math.pi / 2], 1)
