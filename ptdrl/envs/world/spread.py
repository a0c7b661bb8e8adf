"""Several maps at once (``map.pool.every: spread``): one world whose envs drive different maps.

The pool's maps are laid out side by side on one composite grid, each in its own tile and
separated by :data:`TILE_GAP_M` of wall (:func:`compose_maps`). The world, the lidar, the
cost-map, the crowd's walls and the DWA then run on that grid unchanged and batched, and env
``i`` of a batch drives map ``i mod N`` (:meth:`TiledGoalFields.env_tiles`). Every map ends at
its own edge, as it does alone: the space past it is wall (``map.outside_is: free`` adds its
free ring inside the map, :func:`~ptdrl.envs.world.maps.pad_free`).

The goal fields stay per map (:class:`TiledGoalFields`): a goal's field covers only its own
map's planning grid. On the composite grid they would take ``N`` times more memory each (the
16 procedural hospitals of the generalisation ablation: ~30 GB instead of ~1.2 GB). A flat
planning cell is ``tile * M + local``, ``M`` the cells of the largest map's planning grid and
``local`` the cell's index in its own map's fields. TorchRL and Gymnasium batch identical envs
over one world; nothing there lays several maps into one batched simulator, hence this module.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ptdrl.envs.lookup import take
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import MapError, OccupancyMap
from ptdrl.envs.world.ros_map import MAX_GRID_CELLS

TILE_GAP_M = 1.0  # m of wall between two maps' tiles (any gap of one cell or more is the same
# world: a map's free space ends at its edge either way; 1 m keeps the tiles apart on a plot)


@dataclass
class TiledGoalFields(GoalFields):
    """:class:`GoalFields` of ``T`` maps laid out by :func:`compose_maps` (composite-grid
    coordinates, m). ``shape`` is ``(T, M)``; ``traversable`` is ``[T, M]``; ``distance``,
    ``next_cell`` and ``lookahead`` are ``[K, M]`` over each goal's own tile (``next_cell`` and
    ``lookahead`` hold flat cells ``tile * M + local``, int32); ``start_cells`` and
    ``nearest_traversable`` are ``[T * M]``.

    Extra attributes: ``tile_origin [T, 2]`` (m, lower-left corner of each tile's planning
    grid), ``tile_width [T]`` and ``tile_height [T]`` (planning cells), ``goal_tile [K]``,
    ``tile_goal_offset [T]`` and ``tile_goal_count [T]`` (the goals of tile ``t`` are
    ``offset[t] : offset[t] + count[t]``), and the layout: tile ``t`` covers the rectangle of
    column ``t mod columns`` and row ``t // columns`` of ``pitch`` (m) from ``(0, 0)``."""

    tile_origin: torch.Tensor | None = None
    tile_width: torch.Tensor | None = None
    tile_height: torch.Tensor | None = None
    goal_tile: torch.Tensor | None = None
    tile_goal_offset: torch.Tensor | None = None
    tile_goal_count: torch.Tensor | None = None
    columns: int = 1
    pitch: tuple[float, float] = (1.0, 1.0)
    tile_names: tuple[str, ...] = ()

    @property
    def num_tiles(self) -> int:
        return self.shape[0]

    @property
    def cells_per_tile(self) -> int:
        """``M``: planning cells of the largest map (every tile's storage is padded to it)."""
        return self.shape[1]

    def to(self, device: torch.device | str) -> TiledGoalFields:
        moved = {
            f.name: getattr(self, f.name).to(device)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), torch.Tensor)
        }
        return dataclasses.replace(self, **moved, _route_cache={})

    # --- tiles -------------------------------------------------------------------------------

    def tile_of_xy(self, xy: torch.Tensor) -> torch.Tensor:
        """The tile ``[...]`` (int64) whose rectangle holds each point ``[..., 2]`` (m); points
        past the layout's edge get the nearest tile."""
        rows = math.ceil(self.num_tiles / self.columns)
        col = (xy[..., 0] / self.pitch[0]).floor().long().clamp(0, self.columns - 1)
        row = (xy[..., 1] / self.pitch[1]).floor().long().clamp(0, rows - 1)
        return (row * self.columns + col).clamp(max=self.num_tiles - 1)

    def env_tiles(self, batch_size: int) -> torch.Tensor:
        """The tile ``[batch_size]`` that each env of a batch drives: env ``i``, tile ``i mod T``."""
        return torch.arange(batch_size, device=self.device) % self.num_tiles

    def group_by_tile(self, cells: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(offsets [T], counts [T])`` of sorted flat cells ``[N]`` per tile: the cells of tile
        ``t`` are ``cells[offsets[t] : offsets[t] + counts[t]]``."""
        counts = torch.bincount(cells // self.cells_per_tile, minlength=self.num_tiles)
        return torch.cumsum(counts, 0) - counts, counts

    def _split(self, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        m = self.cells_per_tile
        return cell // m, cell % m

    # --- the lookups of GoalFields, per tile ---------------------------------------------------

    def flat_cell(self, xy: torch.Tensor) -> torch.Tensor:
        t = self.tile_of_xy(xy)
        origin, w, h = self.tile_origin[t], self.tile_width[t], self.tile_height[t]
        col = ((xy[..., 0] - origin[..., 0]) / self.resolution).floor().long()
        row = ((xy[..., 1] - origin[..., 1]) / self.resolution).floor().long()
        col = torch.minimum(col.clamp_min(0), w - 1)
        row = torch.minimum(row.clamp_min(0), h - 1)
        return take(self.nearest_traversable, t * self.cells_per_tile + row * w + col)

    def cell_xy(self, flat: torch.Tensor) -> torch.Tensor:
        t, local = self._split(flat)
        w, origin = self.tile_width[t], self.tile_origin[t]
        x = origin[..., 0] + ((local % w).to(torch.float32) + 0.5) * self.resolution
        y = origin[..., 1] + ((local // w).to(torch.float32) + 0.5) * self.resolution
        return torch.stack([x, y], dim=-1)

    def distance_from_cell(self, goal: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        """Path length (m) ``[...]``; inf where ``cell`` lies in another map than ``goal``."""
        t, local = self._split(cell)
        d = take(self.distance, goal * self.cells_per_tile + local)
        return torch.where(take(self.goal_tile, goal) == t, d, torch.full_like(d, math.inf))

    def waypoint_from_cell(self, goal: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        """Look-ahead point (m); the cell's own centre where it lies in another map than
        ``goal``."""
        t, local = self._split(cell)
        ahead = take(self.lookahead, goal * self.cells_per_tile + local)
        return self.cell_xy(torch.where(take(self.goal_tile, goal) == t, ahead, cell))

    def next_cells(self, goal: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        t, local = self._split(cell)
        nxt = take(self.next_cell, goal * self.cells_per_tile + local)
        return torch.where(take(self.goal_tile, goal) == t, nxt, cell)

    def distance_to_goals(self, cell: torch.Tensor) -> torch.Tensor:
        t, local = self._split(cell)
        d = self.distance[:, local].T  # [B, K]
        same = self.goal_tile[None] == t[:, None]
        return torch.where(same, d, torch.full_like(d, math.inf))

    def fixed_goal_indices(self, n: int) -> torch.Tensor:
        raise MapError(
            f"{self.map_name}: fixed routes (map.routes) cannot be driven with map.pool.every: "
            f"spread; use sampled routes (map.routes: null), or every: <batch steps>"
        )

    def route_starts(self, min_length: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        key = float(min_length)
        if key not in self._route_cache:
            m = self.cells_per_tile
            ok = torch.isfinite(self.distance) & (self.distance >= min_length)
            ok &= self.start_cells.view(self.num_tiles, m)[self.goal_tile]
            goal_idx, local = ok.nonzero(as_tuple=True)  # row-major: grouped by goal
            counts = torch.bincount(goal_idx, minlength=self.num_goals)
            offsets = torch.cumsum(counts, 0) - counts
            self._route_cache[key] = (self.goal_tile[goal_idx] * m + local, offsets, counts)
        return self._route_cache[key]

    def sample_routes(
        self,
        n: int,
        min_length: float,
        generator: torch.Generator,
        tiles: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` random routes, route ``i`` in the map of ``tiles[i]`` (required)."""
        if tiles is None or tiles.shape != (n,):
            raise ValueError(f"{self.map_name}: sample_routes needs the tile [n={n}] of each route")
        cells, offsets, counts = self.route_starts(min_length)
        ok = (counts > 0)[None] & (self.goal_tile[None] == tiles[:, None])  # [n, K]
        empty = sorted(set(tiles[~ok.any(1)].tolist()))
        if empty:
            names = [self.tile_names[t] for t in empty]
            raise MapError(
                f"{self.map_name}: a route cannot be sampled on map(s) {names}: no start lies at "
                f"least {min_length} m (field 'route_min_length') along a path from a goal"
            )
        goal = torch.multinomial(ok.float(), 1, generator=generator)[:, 0]
        u = torch.rand(n, generator=generator, device=self.device)
        pick = offsets[goal] + (u * counts[goal]).long().clamp(max=counts[goal] - 1)
        return self.cell_xy(cells[pick]), goal


def compose_maps(
    maps: Sequence[tuple[OccupancyMap, GoalFields]],
) -> tuple[OccupancyMap, TiledGoalFields]:
    """One composite map and its tiled goal fields from ``N >= 2`` maps with their fields
    (planned alone, :func:`~ptdrl.envs.world.build.plan_fields`), map ``t`` in tile ``t``: a
    grid of tiles about as wide as high (m), each tile the largest map plus :data:`TILE_GAP_M`,
    origin ``(0, 0)``. Map ``t`` is moved rigidly (whole cells of its grid), its places and goal
    names prefixed ``<t>/``. ``MapError`` where the maps' grids differ in resolution or the
    composite grid would exceed :data:`~ptdrl.envs.world.ros_map.MAX_GRID_CELLS`."""
    if len(maps) < 2:
        raise MapError(f"compose_maps: spread needs >= 2 maps, got {len(maps)}")
    occs, fields = [m for m, _ in maps], [f for _, f in maps]
    for what, values in (
        ("map.resolution", [o.resolution for o in occs]),
        ("map.planning_resolution", [f.resolution for f in fields]),
    ):
        if len(set(values)) > 1:
            raise MapError(
                f"map.pool.every: spread lays the maps on one grid and needs one {what}, got "
                f"{sorted(set(values))} ({', '.join(o.name for o in occs)})"
            )
    res = occs[0].resolution
    gap = math.ceil(TILE_GAP_M / res)
    tile_h = max(o.shape[0] for o in occs) + gap  # cells
    tile_w = max(o.shape[1] for o in occs) + gap
    n = len(occs)
    columns = min(n, max(1, round(math.sqrt(n * tile_h / tile_w))))
    rows = math.ceil(n / columns)
    height, width = rows * tile_h - gap, columns * tile_w - gap
    if height * width > MAX_GRID_CELLS:
        raise MapError(
            f"map.pool.every: spread: {n} maps laid side by side make a grid of "
            f"{height * width:,} cells at {res} m, more than {MAX_GRID_CELLS:,}; spread fewer "
            f"maps, or drive them in turn (every: <batch steps>)"
        )
    occupied = np.ones((height, width), dtype=bool)
    shifts, places = [], {}
    for t, occ in enumerate(occs):
        r0, c0 = (t // columns) * tile_h, (t % columns) * tile_w
        h, w = occ.shape
        occupied[r0 : r0 + h, c0 : c0 + w] = occ.occupied.cpu().numpy()
        shift = (c0 * res - occ.origin[0], r0 * res - occ.origin[1])  # m, map frame -> composite
        shifts.append(shift)
        places.update(
            {f"{t}/{k}": (x + shift[0], y + shift[1]) for k, (x, y) in occ.places.items()}
        )
    name = f"spread of {n} maps ({', '.join(o.name for o in occs)})"
    composite = OccupancyMap.from_occupancy(occupied, res, (0.0, 0.0), name, places)
    return composite, _tile_fields(fields, shifts, columns, (tile_w * res, tile_h * res), name)


def _tile_fields(
    fields: Sequence[GoalFields],
    shifts: Sequence[tuple[float, float]],
    columns: int,
    pitch: tuple[float, float],
    name: str,
) -> TiledGoalFields:
    """The fields of each map, moved by its shift (m) and padded to one tile size."""
    m = max(f.shape[0] * f.shape[1] for f in fields)
    if len(fields) * m >= 2**31:
        raise MapError(f"{name}: {len(fields)} x {m:,} planning cells overflow int32 cell indices")
    counts = torch.tensor([f.num_goals for f in fields], dtype=torch.long)
    offsets = (torch.cumsum(counts, 0) - counts).tolist()
    # Filled in place, map by map (not padded copies, then a cat: twice the memory at the peak)
    k_all, t_all = int(counts.sum()), len(fields)
    dist = torch.full((k_all, m), math.inf)
    nxt, look = (torch.empty(k_all, m, dtype=torch.int32) for _ in range(2))  # (half of int64)
    trav, start = (torch.zeros(t_all, m, dtype=torch.bool) for _ in range(2))
    nearest = torch.arange(t_all * m, dtype=torch.long)  # padding cells lead to themselves
    goals, names = torch.empty(k_all, 2), []
    for t, (f, (sx, sy)) in enumerate(zip(fields, shifts, strict=True)):
        k, cells = f.distance.shape
        rows, base = slice(offsets[t], offsets[t] + k), t * m
        dist[rows, :cells] = f.distance.cpu()
        for src, out in ((f.next_cell, nxt), (f.lookahead, look)):
            out[rows, :cells] = src.cpu() + base
            out[rows, cells:] = torch.arange(base + cells, base + m, dtype=torch.int32)
        trav[t, :cells] = f.traversable.cpu().reshape(-1)
        roomy = f.start_cells if f.start_cells is not None else f.traversable.reshape(-1)
        start[t, :cells] = roomy.cpu()
        if f.nearest_traversable is not None:
            nearest[base : base + cells] = f.nearest_traversable.cpu() + base
        goals[rows] = f.goals.cpu() + torch.tensor([sx, sy], dtype=torch.float32)
        names += [f"{t}/{g}" for g in f.goal_names]
    origin = [
        (f.origin[0] + sx, f.origin[1] + sy) for f, (sx, sy) in zip(fields, shifts, strict=True)
    ]
    return TiledGoalFields(
        resolution=fields[0].resolution,
        origin=(0.0, 0.0),
        shape=(len(fields), m),
        traversable=trav,
        goals=goals,
        goal_names=names,
        distance=dist,
        next_cell=nxt,
        lookahead=look,
        map_name=name,
        start_cells=start.reshape(-1),
        nearest_traversable=nearest,
        tile_origin=torch.tensor(origin, dtype=torch.float32),
        tile_width=torch.tensor([f.shape[1] for f in fields], dtype=torch.long),
        tile_height=torch.tensor([f.shape[0] for f in fields], dtype=torch.long),
        goal_tile=torch.repeat_interleave(torch.arange(t_all), counts),
        tile_goal_offset=torch.tensor(offsets, dtype=torch.long),
        tile_goal_count=counts,
        columns=columns,
        pitch=pitch,
        tile_names=tuple(f.map_name for f in fields),
    )
