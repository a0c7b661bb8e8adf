"""Rolling local cost-map with ROS ``costmap_2d`` semantics (obstacle + inflation layers).

The obstacle layer marks the cells of the current scan's hits (humans appear only where the
lidar sees them); the inflation layer applies ROS's cost function to the exact Euclidean cell
distance to the nearest obstacle cell:

* 254 (LETHAL) on an obstacle cell, 253 (INSCRIBED) within the robot's inscribed radius,
* ``floor(252 * exp(-k * (d - r_inscribed)))`` up to the inflation radius (ROS propagates to
  ``ceil(inflation_radius / res)`` cells), 0 beyond.

Costs are ``uint8`` ``[B, S, S]`` (row = y, column = x, as ``nav_msgs/OccupancyGrid``);
``to_occupancy_grid`` gives ROS's published 0-100 scale (int8, -1 unknown) and
``to_occupancy_grid_uint8`` the same as uint8 with unknown as 0 (NavEnv's observation). Batched
over environments, each with its own inflation radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ptdrl.envs.lookup import take

LETHAL = 254
INSCRIBED = 253


@dataclass(frozen=True)
class CostmapConfig:
    """Local cost-map parameters; defaults live in ``conf/costmap/``."""

    size_cells: int  # S: the window is S x S cells
    resolution: float  # m / cell
    cost_scaling_factor: float  # k of the inflation decay (1/m)
    inscribed_radius: float  # m, the robot's inscribed radius
    footprint_padding: float  # m added to it: obstacles are cell centres, bodies touch cell edges
    obstacle_range: float  # m, hits farther than this are not marked
    egocentric: bool  # False: world-aligned rolling window (ROS); True: rotated with the heading

    def __post_init__(self) -> None:
        if self.size_cells < 1 or self.resolution <= 0 or self.cost_scaling_factor < 0:
            raise ValueError(f"costmap: invalid size/resolution/cost_scaling_factor in {self}")

    @property
    def size_m(self) -> float:
        return self.size_cells * self.resolution


@dataclass
class LocalCostmap:
    """One batched cost-map. ``costs [B, S, S]`` uint8; ``origin [B, 2]`` world (m) of the
    window's lower-left corner in its own frame; ``yaw [B]`` the window's rotation (0 unless
    egocentric); ``center [B, 2]`` the robot position it was built around."""

    costs: torch.Tensor
    origin: torch.Tensor
    yaw: torch.Tensor
    center: torch.Tensor
    resolution: float
    distance_sq: torch.Tensor | None = None  # [B, S, S] int16 cells² to the nearest obstacle cell

    def world_to_window(self, xy: torch.Tensor) -> torch.Tensor:
        """World points ``[B, ..., 2]`` -> window-frame coordinates in cells ``[B, ..., 2]``
        (``(x, y)`` continuous; cell ``(row, col) = floor((y, x))``)."""
        return torch.stack(self.world_to_window_xy(xy[..., 0], xy[..., 1]), -1)

    def world_to_window_xy(
        self, x: torch.Tensor, y: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`world_to_window` on separate coordinates ``x, y [B, ...]`` (m), returned as
        ``(x, y)`` in cells (contiguous [B, N] tensors are much cheaper on CPU than [B, N, 2])."""
        shape = (x.shape[0],) + (1,) * (x.dim() - 1)
        c, s = self.yaw.cos().reshape(shape), self.yaw.sin().reshape(shape)
        rel_x = x - self.center[:, 0].reshape(shape)
        rel_y = y - self.center[:, 1].reshape(shape)
        local_x = c * rel_x + s * rel_y
        local_y = -s * rel_x + c * rel_y
        off = self.center - self.origin  # in the window frame, robot offset from the corner
        return (
            (local_x + off[:, 0].reshape(shape)) / self.resolution,
            (local_y + off[:, 1].reshape(shape)) / self.resolution,
        )

    def cell_centers_world(self) -> torch.Tensor:
        """World ``(x, y)`` of every cell centre, ``[B, S, S, 2]``."""
        s = self.costs.shape[-1]
        ij = (
            torch.arange(s, device=self.costs.device, dtype=torch.float32) + 0.5
        ) * self.resolution
        gy, gx = torch.meshgrid(ij, ij, indexing="ij")
        local = torch.stack([gx, gy], -1)[None] - (self.center - self.origin)[:, None, None]
        c, sn = self.yaw.cos()[:, None, None], self.yaw.sin()[:, None, None]
        wx = c * local[..., 0] - sn * local[..., 1]
        wy = sn * local[..., 0] + c * local[..., 1]
        return torch.stack([wx, wy], -1) + self.center[:, None, None]


def window_origin(robot_xy: torch.Tensor, cfg: CostmapConfig) -> torch.Tensor:
    """World-aligned rolling window corner ``[B, 2]``: ``robot - size/2`` snapped to the grid
    (ROS ``updateOrigin`` moves the window by whole cells). Egocentric: centred on the robot."""
    corner = robot_xy - cfg.size_m / 2
    if cfg.egocentric:
        return corner
    return torch.floor(corner / cfg.resolution) * cfg.resolution


def build_costmap(
    robot_xy: torch.Tensor,
    heading: torch.Tensor,
    ranges: torch.Tensor,
    beam_angles: torch.Tensor,
    max_range: float,
    inflation_radius: torch.Tensor,
    cfg: CostmapConfig,
) -> LocalCostmap:
    """Cost-map around each robot from its scan.

    ``robot_xy [B, 2]`` m, ``heading [B]`` rad, ``ranges [B, N]`` m at ``beam_angles [N]`` rad
    (relative to the heading), ``inflation_radius [B]`` m. Returns a ``LocalCostmap``.
    """
    b, s = robot_xy.shape[0], cfg.size_cells
    yaw = heading if cfg.egocentric else torch.zeros_like(heading)
    origin = window_origin(robot_xy, cfg)
    cmap = LocalCostmap(
        costs=torch.zeros(b, s, s, dtype=torch.uint8, device=robot_xy.device),
        origin=origin,
        yaw=yaw,
        center=robot_xy,
        resolution=cfg.resolution,
    )
    angles = heading[:, None] + beam_angles[None]
    hit_x = robot_xy[:, :1] + ranges * angles.cos()
    hit_y = robot_xy[:, 1:] + ranges * angles.sin()
    valid = (ranges < max_range) & (ranges <= cfg.obstacle_range)
    obstacles = mark_cells(*cmap.world_to_window_xy(hit_x, hit_y), valid, s)
    cmap.costs, cmap.distance_sq = inflate(obstacles, inflation_radius, cfg, with_distance=True)
    return cmap


def mark_cells(x: torch.Tensor, y: torch.Tensor, valid: torch.Tensor, size: int) -> torch.Tensor:
    """Boolean grid ``[B, S, S]`` with the cells containing the points ``(x, y) [B, N]`` (window
    coordinates in cells, :meth:`LocalCostmap.world_to_window_xy`) set, for the points where
    ``valid [B, N]`` and inside the window."""
    b = x.shape[0]
    col = x.floor().long()
    row = y.floor().long()
    ok = valid & (col >= 0) & (col < size) & (row >= 0) & (row < size)
    flat = torch.arange(b, device=col.device)[:, None] * size * size + row * size + col
    # Points that are not marked go to a spare last cell (cheaper than compressing the index).
    spare = b * size * size
    grid = torch.zeros(spare + 1, dtype=torch.bool, device=col.device)
    grid.index_fill_(0, torch.where(ok, flat, spare).reshape(-1), True)
    return grid[:spare].reshape(b, size, size)


def obstacle_distance_sq(obstacles: torch.Tensor, max_cells: int) -> torch.Tensor:
    """Exact squared Euclidean distance (in cells², int16) from each cell centre to the nearest
    obstacle cell centre, ``[B, S, S]``; values beyond ``max_cells²`` are only guaranteed to be
    larger than ``max_cells²``.

    Separable: exact 1D distances along rows, capped at ``max_cells + 1`` (min-plus doubling:
    after the shifts 1, 2, 4, ... every offset up to their sum has been tried at its exact cost),
    then ``min over |dy| <= max_cells of g(y + dy)² + dy²`` along columns. int16 throughout:
    g² + dy² <= 2 * (max_cells + 1)² fits easily.
    """
    s = obstacles.shape[-1]
    cap = max_cells + 1
    g = (~obstacles).to(torch.int16).mul_(cap)  # 0 on obstacles (arithmetic: torch.where is slow)
    k = 1
    while k < cap:  # shifts 1, 2, ..., k sum to 2k - 1 >= cap when the loop ends
        torch.minimum(g[..., k:], g[..., :-k] + k, out=g[..., k:])
        torch.minimum(g[..., :-k], g[..., k:] + k, out=g[..., :-k])
        k *= 2
    g2 = g * g
    best = g2.clone()
    padded = torch.nn.functional.pad(g2, (0, 0, max_cells, max_cells), value=cap**2)
    for dy in range(1, max_cells + 1):
        nearer = torch.minimum(
            padded[:, max_cells + dy : max_cells + dy + s],
            padded[:, max_cells - dy : max_cells - dy + s],
        )
        torch.minimum(best, nearer.add_(dy * dy), out=best)
    return best


def inflation_lut(inflation_radius: torch.Tensor, cfg: CostmapConfig, max_sq: int) -> torch.Tensor:
    """Cost per squared cell distance, ``[B, max_sq + 1]`` uint8 (ROS caches the same table):
    254 at 0, 253 within the inscribed radius, ``floor(252 exp(-k (d - r_in)))`` up to
    ``ceil(inflation_radius / res)`` cells, 0 beyond."""
    res = cfg.resolution
    d_sq = torch.arange(max_sq + 1, device=inflation_radius.device, dtype=torch.float32)
    d_m = d_sq.sqrt() * res
    inscribed = cfg.inscribed_radius + cfg.footprint_padding
    decay = 252.0 * torch.exp(-cfg.cost_scaling_factor * (d_m - inscribed))
    cost = torch.floor(decay.clamp(max=252.0))
    cost = torch.where(d_m <= inscribed, float(INSCRIBED), cost)
    cost[0] = float(LETHAL)
    cell_radius = torch.ceil(inflation_radius / res - 1e-6)  # ROS cellDistance(): ceil(r / res)
    reach = d_sq[None] <= (cell_radius**2)[:, None]
    return torch.where(reach, cost[None], 0.0).to(torch.uint8)


def inflate(
    obstacles: torch.Tensor,
    inflation_radius: torch.Tensor,
    cfg: CostmapConfig,
    with_distance: bool = False,
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """ROS inflation of an obstacle grid ``[B, S, S]`` with per-env ``inflation_radius [B]`` (m).

    Returns uint8 costs ``[B, S, S]`` (and the int16 squared cell distances if ``with_distance``).
    """
    cells = torch.ceil(inflation_radius / cfg.resolution - 1e-6)
    max_cells = max(int(cells.max().item()) if cells.numel() else 0, 1)
    d_sq = obstacle_distance_sq(obstacles, max_cells)
    lut = inflation_lut(inflation_radius, cfg, (max_cells + 1) ** 2)
    b = obstacles.shape[0]
    costs = lut.gather(1, d_sq.reshape(b, -1).long()).reshape(obstacles.shape)
    return (costs, d_sq) if with_distance else costs


def _translation_table() -> torch.Tensor:
    """ROS ``costmap_2d_publisher`` cost -> OccupancyGrid value table (int8, 256 entries)."""
    table = torch.zeros(256, dtype=torch.int16)
    i = torch.arange(1, 253)
    table[1:253] = 1 + (97 * (i - 1)) // 251
    table[253] = 99
    table[254] = 100
    table[255] = -1
    return table.to(torch.int8)


OCCUPANCY_GRID_TABLE = _translation_table()


def to_occupancy_grid(costs: torch.Tensor) -> torch.Tensor:
    """uint8 costs ``[...]`` -> ROS OccupancyGrid values 0..100 (int8, -1 for unknown)."""
    return take(OCCUPANCY_GRID_TABLE.to(costs.device), costs.int())


# NavEnv's observation and the datasets' unit: OccupancyGrid 0-100 as uint8, unknown (-1) as 0.
OCCUPANCY_GRID_UINT8_TABLE = OCCUPANCY_GRID_TABLE.clamp_min(0).to(torch.uint8)


def to_occupancy_grid_uint8(costs: torch.Tensor) -> torch.Tensor:
    """uint8 costs ``[...]`` -> uint8 ``to_occupancy_grid(costs).clamp_min(0)`` (0-100, unknown
    as 0; one table lookup): what a robot's OccupancyGrid gives, and what the VAE reads."""
    return take(OCCUPANCY_GRID_UINT8_TABLE.to(costs.device), costs.int())
