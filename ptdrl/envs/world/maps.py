"""Static occupancy maps with a signed distance field, the base of the simulated world.

Convention (ROS ``nav_msgs/OccupancyGrid``): ``occupied[i, j]`` is row ``i`` (y) and column
``j`` (x); cell ``(i, j)`` covers ``[ox + j*res, ox + (j+1)*res) x [oy + i*res, oy + (i+1)*res)``
where ``(ox, oy) = origin``. Row 0 is the lowest y (image files are flipped on load).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import torch
from scipy import ndimage

from ptdrl.envs.lookup import take, take_rows


class MapError(ValueError):
    """A map could not be loaded or used; the message names the file and the field."""


@dataclass(frozen=True)
class OccupancyMap:
    """A static 2D map on a regular grid, with its signed distance field (SDF).

    Attributes:
        occupied: ``[H, W]`` bool, True where the cell is an obstacle (unknown counts as occupied).
        resolution: cell size in metres.
        origin: world ``(x, y)`` in metres of the lower-left corner of cell ``(0, 0)``.
        signed_distance: ``[H, W]`` float32 metres, at cell centres: distance from the centre to
            the nearest occupied cell's boundary (approximately ``EDT - res/2``), negative inside.
        distance_gradient: ``[2, H, W]`` float32 unit-less ``(d/dx, d/dy)`` of ``signed_distance``.
        name: human-readable name (file path or generator seed).
        places: named places, world ``(x, y)`` metres (e.g. rooms of the procedural hospital).
    """

    occupied: torch.Tensor
    resolution: float
    origin: tuple[float, float]
    signed_distance: torch.Tensor
    distance_gradient: torch.Tensor
    name: str = "map"
    places: dict[str, tuple[float, float]] = field(default_factory=dict)

    @classmethod
    def from_occupancy(
        cls,
        occupied: np.ndarray | torch.Tensor,
        resolution: float,
        origin: tuple[float, float],
        name: str = "map",
        places: dict[str, tuple[float, float]] | None = None,
    ) -> OccupancyMap:
        """Build a map (and its distance field) from a ``[H, W]`` boolean occupancy array."""
        occ = np.asarray(
            occupied.cpu().numpy() if isinstance(occupied, torch.Tensor) else occupied, dtype=bool
        )
        if occ.ndim != 2 or occ.size == 0:
            raise MapError(f"{name}: occupancy must be a non-empty 2D array, got shape {occ.shape}")
        if resolution <= 0:
            raise MapError(f"{name}: field 'resolution' must be positive, got {resolution}")
        if occ.all():
            raise MapError(f"{name}: the map has no free space (every cell is occupied or unknown)")
        sdf = signed_distance_field(occ, resolution)
        gy, gx = np.gradient(sdf, resolution)
        grad = np.stack([gx, gy]).astype(np.float32)
        return cls(
            occupied=torch.from_numpy(occ.copy()),
            resolution=float(resolution),
            origin=(float(origin[0]), float(origin[1])),
            signed_distance=torch.from_numpy(sdf),
            distance_gradient=torch.from_numpy(grad),
            name=name,
            places=dict(places or {}),
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` in cells."""
        return tuple(self.occupied.shape)  # type: ignore[return-value]

    @property
    def size_m(self) -> tuple[float, float]:
        """``(width, height)`` in metres."""
        h, w = self.shape
        return (w * self.resolution, h * self.resolution)

    @property
    def device(self) -> torch.device:
        return self.occupied.device

    def to(self, device: torch.device | str) -> OccupancyMap:
        """A copy with all tensors on ``device``."""
        return OccupancyMap(
            occupied=self.occupied.to(device),
            resolution=self.resolution,
            origin=self.origin,
            signed_distance=self.signed_distance.to(device),
            distance_gradient=self.distance_gradient.to(device),
            name=self.name,
            places=dict(self.places),
        )

    @cached_property
    def _distance_table(self) -> torch.Tensor:
        """``[H*W, 12]``: signed distance and its gradient (3 values) at the cell and at its
        neighbours ``(+0, +1)``, ``(+1, +0)``, ``(+1, +1)`` (row, col; clamped at the border), so
        that a bilinear lookup is one gather. Used by :meth:`distance`."""
        h, w = self.shape
        field = torch.cat([self.signed_distance[None], self.distance_gradient], 0)  # [3, H, W]
        rows = torch.arange(h, device=field.device)
        cols = torch.arange(w, device=field.device)
        r1, c1 = (rows + 1).clamp(max=h - 1), (cols + 1).clamp(max=w - 1)
        corners = [field, field[:, :, c1], field[:, r1], field[:, r1][:, :, c1]]
        return torch.cat(corners, 0).reshape(12, -1).T.contiguous()

    @cached_property
    def ray_tables(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat tables on the map padded by one ring of occupied cells, ``(H+2)*(W+2)`` each:
        occupancy (bool) and a safe sphere-tracing step in cells, ``max(EDT - sqrt(2), 0)``: no
        point of a cell is closer than that to an occupied cell. Used by the lidar."""
        occ = torch.nn.functional.pad(self.occupied[None].float(), (1, 1, 1, 1), value=1.0)[0]
        step = (self.signed_distance / self.resolution - (math.sqrt(2) - 0.5)).clamp_min(0.0)
        step = torch.nn.functional.pad(step, (1, 1, 1, 1), value=0.0)
        return (occ > 0.5).reshape(-1), step.reshape(-1).contiguous()

    # --- geometry helpers (batched, any leading shape) -------------------------------------

    def world_to_cell(self, xy: torch.Tensor) -> torch.Tensor:
        """World points ``[..., 2]`` (m) -> integer cells ``[..., 2]`` as ``(row, col)``, unclamped."""
        col = torch.floor((xy[..., 0] - self.origin[0]) / self.resolution)
        row = torch.floor((xy[..., 1] - self.origin[1]) / self.resolution)
        return torch.stack([row, col], dim=-1).long()

    def cell_center(self, rc: torch.Tensor) -> torch.Tensor:
        """Integer cells ``[..., 2]`` ``(row, col)`` -> world centres ``[..., 2]`` ``(x, y)`` in m."""
        x = self.origin[0] + (rc[..., 1].to(torch.float32) + 0.5) * self.resolution
        y = self.origin[1] + (rc[..., 0].to(torch.float32) + 0.5) * self.resolution
        return torch.stack([x, y], dim=-1)

    def is_occupied(self, xy: torch.Tensor) -> torch.Tensor:
        """Occupancy of the cell containing each point ``[..., 2]``; outside the map is occupied."""
        rc = self.world_to_cell(xy)
        h, w = self.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)
        flat = rc[..., 0].clamp(0, h - 1) * w + rc[..., 1].clamp(0, w - 1)
        return torch.where(inside, take(self.occupied, flat), torch.ones_like(inside))

    def distance(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Bilinear signed distance (m) ``[...]`` and its gradient ``[..., 2]`` at points ``[..., 2]``.

        Points outside the map get the border value (the border should be walls or unknown).
        """
        h, w = self.shape
        u = (xy[..., 0] - self.origin[0]) / self.resolution - 0.5
        v = (xy[..., 1] - self.origin[1]) / self.resolution - 0.5
        u = u.clamp(0.0, w - 1.0)
        v = v.clamp(0.0, h - 1.0)
        j0 = u.floor().long().clamp(max=w - 2) if w > 1 else u.floor().long()
        i0 = v.floor().long().clamp(max=h - 2) if h > 1 else v.floor().long()
        fu = (u - j0).unsqueeze(-1)
        fv = (v - i0).unsqueeze(-1)
        corners = take_rows(self._distance_table, i0 * w + j0).unflatten(-1, (4, 3))
        c00, c01, c10, c11 = corners.unbind(-2)
        val = (c00 * (1 - fu) + c01 * fu) * (1 - fv) + (c10 * (1 - fu) + c11 * fu) * fv
        return val[..., 0], val[..., 1:]


def pad_free(occ_map: OccupancyMap, margin: float) -> OccupancyMap:
    """``occ_map`` inside a ring of free ground ``margin`` m wide (whole cells, rounded up): the
    space past the map's edge is free (``map.outside_is: free``, e.g. a BARN field that opens
    onto open ground) up to the ring's outer edge, where the world ends as everywhere (the
    distance field treats cells past the array as occupied). The origin moves out by the
    ring's width; places are kept."""
    if not (math.isfinite(margin) and margin > 0):
        raise MapError(f"{occ_map.name}: map.outside_margin must be > 0 m, got {margin}")
    n = math.ceil(margin / occ_map.resolution - 1e-9)
    occ = np.pad(occ_map.occupied.cpu().numpy(), n, constant_values=False)
    shift = n * occ_map.resolution
    origin = (occ_map.origin[0] - shift, occ_map.origin[1] - shift)
    return OccupancyMap.from_occupancy(
        occ, occ_map.resolution, origin, occ_map.name, occ_map.places
    )


def signed_distance_field(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """Signed distance (m) at cell centres to the boundary of the occupied cells, ``[H, W]`` float32.

    Free cells: Euclidean distance to the nearest occupied cell centre minus half a cell.
    Occupied cells: minus (distance to the nearest free cell centre minus half a cell).
    Cells outside the array count as occupied.
    """
    padded = np.pad(occupied, 1, constant_values=True)
    free_dist = ndimage.distance_transform_edt(~padded)[1:-1, 1:-1]
    occ_dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    sdf = np.where(occupied, -(occ_dist - 0.5), free_dist - 0.5) * resolution
    return sdf.astype(np.float32)
