"""Grid shortest paths on a static map: geodesic distance fields to a bank of goal places.

One Dijkstra per goal (``scipy.sparse.csgraph``, C speed) on an 8-connected planning grid whose
cells keep ``clearance`` metres from every obstacle. From each field we keep, per cell, the next
cell on a shortest path (steepest descent) and a look-ahead cell a few steps further. Both the
crowd (humans walk between places) and the robot's global planner use these fields, so every
route is planned on the same geometry. All lookups are batched torch gathers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ptdrl.envs.lookup import take
from ptdrl.envs.world.maps import MapError, OccupancyMap

# 8-connected moves (d_row, d_col) and their lengths in cells.
_MOVES = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
ROUTE_GOAL = "route_{}"  # name of the goal of fixed route k (build_goal_fields' fixed_goals)


@dataclass
class GoalFields:
    """Geodesic fields to ``K`` goals on a planning grid of ``[h, w]`` cells.

    Attributes:
        resolution: planning cell size (m).
        origin: world ``(x, y)`` (m) of the lower-left corner of planning cell ``(0, 0)``.
        shape: ``(h, w)``.
        traversable: ``[h, w]`` bool, cells of the connected free space (with clearance).
        goals: ``[K, 2]`` world positions (m) of the goal places (planning-cell centres).
        goal_names: ``K`` names.
        distance: ``[K, h*w]`` float32 length (m) of the planned path from each cell to each
            goal, inf if none.
        next_cell: ``[K, h*w]`` int64 flat index of the next cell towards the goal (least cost).
        lookahead: ``[K, h*w]`` int64 flat index ``lookahead_steps`` cells further along.
        map_name: the source map's name, for error messages.
    """

    resolution: float
    origin: tuple[float, float]
    shape: tuple[int, int]
    traversable: torch.Tensor
    goals: torch.Tensor
    goal_names: list[str]
    distance: torch.Tensor
    next_cell: torch.Tensor
    lookahead: torch.Tensor
    map_name: str
    start_cells: torch.Tensor | None = None  # [h*w] bool, cells roomy enough to start a route
    nearest_traversable: torch.Tensor | None = None  # [h*w] int64, nearest traversable cell
    _route_cache: dict = field(default_factory=dict, repr=False)

    @property
    def num_goals(self) -> int:
        return self.goals.shape[0]

    @property
    def num_tiles(self) -> int:
        """Maps these fields cover: 1 (several: :class:`~ptdrl.envs.world.spread.TiledGoalFields`)."""
        return 1

    @property
    def device(self) -> torch.device:
        return self.distance.device

    def to(self, device: torch.device | str) -> GoalFields:
        """A copy with all tensors on ``device``."""
        return GoalFields(
            resolution=self.resolution,
            origin=self.origin,
            shape=self.shape,
            traversable=self.traversable.to(device),
            goals=self.goals.to(device),
            goal_names=list(self.goal_names),
            distance=self.distance.to(device),
            next_cell=self.next_cell.to(device),
            lookahead=self.lookahead.to(device),
            map_name=self.map_name,
            start_cells=None if self.start_cells is None else self.start_cells.to(device),
            nearest_traversable=None
            if self.nearest_traversable is None
            else self.nearest_traversable.to(device),
        )

    # --- batched lookups ---------------------------------------------------------------------

    def flat_cell(self, xy: torch.Tensor) -> torch.Tensor:
        """World points ``[..., 2]`` -> flat index ``[...]`` of the nearest traversable planning
        cell (a robot hugging a wall is slightly outside the traversable grid)."""
        h, w = self.shape
        col = ((xy[..., 0] - self.origin[0]) / self.resolution).floor().long().clamp(0, w - 1)
        row = ((xy[..., 1] - self.origin[1]) / self.resolution).floor().long().clamp(0, h - 1)
        flat = row * w + col
        return flat if self.nearest_traversable is None else take(self.nearest_traversable, flat)

    def cell_xy(self, flat: torch.Tensor) -> torch.Tensor:
        """Flat planning-cell index ``[...]`` -> world centre ``[..., 2]`` (m)."""
        w = self.shape[1]
        x = self.origin[0] + ((flat % w).to(torch.float32) + 0.5) * self.resolution
        y = self.origin[1] + ((flat // w).to(torch.float32) + 0.5) * self.resolution
        return torch.stack([x, y], dim=-1)

    def distance_to_goal(self, goal: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
        """Path length (m) ``[...]`` from points ``[..., 2]`` to goal indices ``[...]``."""
        return self.distance_from_cell(goal, self.flat_cell(xy))

    def distance_from_cell(self, goal: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        """:meth:`distance_to_goal` from :meth:`flat_cell` indices ``cell [...]``."""
        return take(self.distance, goal * self.distance.shape[1] + cell)

    def waypoint(self, goal: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
        """Look-ahead point ``[..., 2]`` (m) along the shortest path from ``xy`` to ``goal``."""
        return self.waypoint_from_cell(goal, self.flat_cell(xy))

    def waypoint_from_cell(self, goal: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        """:meth:`waypoint` from :meth:`flat_cell` indices ``cell [...]``."""
        return self.cell_xy(take(self.lookahead, goal * self.lookahead.shape[1] + cell))

    def next_cells(self, goal: torch.Tensor, cell: torch.Tensor) -> torch.Tensor:
        """The next flat cell ``[...]`` from ``cell [...]`` towards ``goal [...]``."""
        return self.next_cell[goal, cell]

    def distance_to_goals(self, cell: torch.Tensor) -> torch.Tensor:
        """Path length (m) ``[B, K]`` from flat cells ``[B]`` to every goal, inf if none."""
        return self.distance[:, cell].T

    def fixed_goal_indices(self, n: int) -> torch.Tensor:
        """Goal indices ``[n]`` (int64) of the goals of fixed routes ``0..n-1`` (named
        :data:`ROUTE_GOAL`, planned by :func:`build_goal_fields` with ``fixed_goals``); a
        ``MapError`` if these fields were planned without them."""
        missing = [
            ROUTE_GOAL.format(k) for k in range(n) if ROUTE_GOAL.format(k) not in self.goal_names
        ]
        if missing:
            raise MapError(
                f"{self.map_name}: the goal fields have no goal for the fixed routes {missing}: "
                f"plan them from the same map config (plan_fields with map.routes set)"
            )
        index = [self.goal_names.index(ROUTE_GOAL.format(k)) for k in range(n)]
        return torch.tensor(index, dtype=torch.long, device=self.device)

    def route_starts(self, min_length: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Cells from which each goal is at least ``min_length`` m away along a path.

        Returns ``(cells, offsets, counts)``: the flat cells of goal ``k`` are
        ``cells[offsets[k] : offsets[k] + counts[k]]``. Cached per ``min_length``.
        """
        key = float(min_length)
        if key not in self._route_cache:
            ok = torch.isfinite(self.distance) & (self.distance >= min_length)
            if self.start_cells is not None:
                ok &= self.start_cells[None]
            goal_idx, cells = ok.nonzero(as_tuple=True)  # row-major: grouped by goal
            counts = torch.bincount(goal_idx, minlength=self.num_goals)
            offsets = torch.cumsum(counts, 0) - counts
            self._route_cache[key] = (cells, offsets, counts)
        return self._route_cache[key]

    def sample_routes(
        self,
        n: int,
        min_length: float,
        generator: torch.Generator,
        tiles: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` random routes: start points ``[n, 2]`` (m) and goal indices ``[n]``, each start
        at least ``min_length`` m from its goal along the shortest path, in the traversable
        (robot-radius-inflated) free space. Raises ``MapError`` if no such route exists.
        ``tiles``: the map of each route, for fields of several maps (one map: unused)."""
        cells, offsets, counts = self.route_starts(min_length)
        usable = counts > 0
        if not bool(usable.any()):
            longest = float(self.distance[torch.isfinite(self.distance)].max())
            raise MapError(
                f"{self.map_name}: a route cannot be sampled: no start lies at least "
                f"{min_length} m (field 'route_min_length') along a path from any of the "
                f"{self.num_goals} goals; the longest path on this map is {longest:.1f} m"
            )
        dev = self.device
        goal = torch.multinomial(usable.float(), n, replacement=True, generator=generator)
        u = torch.rand(n, generator=generator, device=dev)
        pick = offsets[goal] + (u * counts[goal]).long().clamp(max=counts[goal] - 1)
        return self.cell_xy(cells[pick]), goal

    def extract_paths(
        self, goal: torch.Tensor, start_xy: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Shortest paths from ``start_xy [B, 2]`` to ``goal [B]`` as padded polylines.

        Returns ``(points [B, L, 2] m, lengths [B])``; rows are padded with the goal point.
        The loop runs over path cells (not environments), all paths advancing together.
        """
        cur = self.flat_cell(start_xy)
        cells = [cur]
        goal_cell = self.flat_cell(self.goals[goal])
        for _ in range(self.next_cell.shape[1]):
            nxt = self.next_cells(goal, cur)
            if bool((nxt == cur).all()):  # every path reached its goal (or cannot move)
                break
            cur = nxt
            cells.append(cur)
        stacked = torch.stack(cells, dim=1)  # [B, L]
        lengths = (stacked != goal_cell[:, None]).sum(1) + 1
        return self.cell_xy(stacked), lengths


def build_goal_fields(
    occ_map: OccupancyMap,
    clearance: float,
    resolution: float = 0.1,
    num_goals: int = 32,
    lookahead_steps: int = 8,
    seed: int = 0,
    include_places: bool = True,
    wall_cost_distance: float = 0.0,
    wall_cost_weight: float = 0.0,
    start_clearance: float = 0.0,
    fixed_goals: np.ndarray | torch.Tensor | None = None,
    fixed_goals_source: str = "",
) -> GoalFields:
    """Plan geodesic fields on ``occ_map`` for a disk of radius ``clearance`` (m).

    Like a ROS global planner on an inflated cost-map, a move within ``wall_cost_distance`` m of
    a wall costs up to ``1 + wall_cost_weight`` times its length (linearly from the clearance), so
    paths keep to the middle of corridors and doors; ``distance`` is still the path's length in m.
    Goals are the map's named places that lie in the largest connected free component (snapped
    to the nearest traversable cell), then farthest-point samples of that component at least
    ``start_clearance`` m from walls until there are ``num_goals``; routes start there too.
    ``fixed_goals [R, 2]`` (m, the goals of fixed routes, ``map.routes``) come first, named
    :data:`ROUTE_GOAL`, each at the traversable cell nearest to it (how far that is from the
    goal is the caller's check; ``fixed_goals_source``: their file, for messages). Raises
    ``MapError`` naming the map when nothing is traversable or a fixed goal lies outside the
    planning grid.
    """
    trav, sdf, origin, shape = _traversable_grid(occ_map, clearance, resolution)
    # Components with the planner's own connectivity: a diagonal move needs both side cells free
    # (no corner cutting, _neighbour_pairs), so it can always be replaced by two straight moves,
    # and the planner's components are the 4-connected ones (ndimage.label's default). Labelled
    # 8-connected, a room joined only through a diagonal gap was in the component, unreachable.
    labels, n = ndimage.label(trav)
    if n == 0:
        raise MapError(
            f"{occ_map.name}: no free space is at least {clearance} m from obstacles "
            f"(map.planning_clearance, at least robot.radius); the robot cannot be placed anywhere"
        )
    sizes = np.bincount(labels.ravel())[1:]
    trav = labels == (int(np.argmax(sizes)) + 1)
    w = shape[1]
    roomy = trav & (sdf >= max(start_clearance, clearance))
    if not roomy.any():
        roomy = trav
    cell_idx = np.flatnonzero(roomy.ravel())
    centres = np.stack(
        [
            origin[0] + (cell_idx % w + 0.5) * resolution,
            origin[1] + (cell_idx // w + 0.5) * resolution,
        ],
        1,
    )
    names, goal_cells = [], []
    nearest = _nearest_cells(trav)
    if fixed_goals is not None:
        h = shape[0]
        for k, (gx, gy) in enumerate(np.asarray(fixed_goals, dtype=float).reshape(-1, 2)):
            col = math.floor((gx - origin[0]) / resolution)
            row = math.floor((gy - origin[1]) / resolution)
            if not (0 <= row < h and 0 <= col < w):
                raise MapError(
                    f"{occ_map.name}: the goal ({gx:g}, {gy:g}) m of route {k} of "
                    f"{fixed_goals_source or 'the fixed routes'} lies outside the map's free "
                    f"space (x {origin[0]:.2f}..{origin[0] + w * resolution:.2f}, "
                    f"y {origin[1]:.2f}..{origin[1] + h * resolution:.2f} m)"
                )
            names.append(ROUTE_GOAL.format(k))
            goal_cells.append(int(nearest[row * w + col]))
    if include_places:
        for name, (px, py) in occ_map.places.items():
            d2 = (centres[:, 0] - px) ** 2 + (centres[:, 1] - py) ** 2
            k = int(np.argmin(d2))
            if d2[k] <= 0.5**2 and cell_idx[k] not in goal_cells:
                names.append(name)
                goal_cells.append(int(cell_idx[k]))
    goal_cells = _farthest_points(
        cell_idx, centres, goal_cells, num_goals, seed, origin, w, resolution
    )
    names += [f"sample_{i}" for i in range(len(names), len(goal_cells))]

    span = max(wall_cost_distance - clearance, 1e-6)
    factor = 1.0 + wall_cost_weight * np.clip((wall_cost_distance - sdf) / span, 0.0, 1.0)
    cost = _dijkstra_fields(trav, factor, resolution, goal_cells)  # [K, h*w]
    next_cell = _descent(cost, trav, factor, resolution)
    dist = _path_lengths(next_cell, cost, shape, resolution)
    look = next_cell
    for _ in range(max(lookahead_steps, 1) - 1):
        look = np.take_along_axis(next_cell, look, axis=1)
    goals = np.stack(
        [
            origin[0] + (np.array(goal_cells) % w + 0.5) * resolution,
            origin[1] + (np.array(goal_cells) // w + 0.5) * resolution,
        ],
        1,
    )
    return GoalFields(
        resolution=resolution,
        origin=origin,
        shape=shape,
        traversable=torch.from_numpy(trav),
        goals=torch.from_numpy(goals.astype(np.float32)),
        goal_names=names,
        distance=torch.from_numpy(dist.astype(np.float32)),
        next_cell=torch.from_numpy(next_cell),
        lookahead=torch.from_numpy(look),
        map_name=occ_map.name,
        start_cells=torch.from_numpy(roomy.ravel()),
        nearest_traversable=torch.from_numpy(nearest),
    )


def _traversable_grid(
    occ_map: OccupancyMap, clearance: float, resolution: float
) -> tuple[np.ndarray, np.ndarray, tuple[float, float], tuple[int, int]]:
    """Planning cells whose centre is more than ``clearance`` from obstacles (and their distance
    to obstacles, m), on a grid cropped to the map's free space."""
    free = (occ_map.signed_distance > clearance).numpy()
    if not free.any():
        raise MapError(
            f"{occ_map.name}: no free space is at least {clearance} m from obstacles "
            f"(map.planning_clearance, at least robot.radius); the robot cannot be placed anywhere"
        )
    rows, cols = np.nonzero(free)
    res = occ_map.resolution
    x0 = occ_map.origin[0] + cols.min() * res - resolution
    y0 = occ_map.origin[1] + rows.min() * res - resolution
    x1 = occ_map.origin[0] + (cols.max() + 1) * res + resolution
    y1 = occ_map.origin[1] + (rows.max() + 1) * res + resolution
    w = math.ceil((x1 - x0) / resolution)
    h = math.ceil((y1 - y0) / resolution)
    gx = x0 + (np.arange(w) + 0.5) * resolution
    gy = y0 + (np.arange(h) + 0.5) * resolution
    pts = torch.from_numpy(np.stack(np.meshgrid(gx, gy), -1).astype(np.float32))
    sdf = occ_map.distance(pts)[0].numpy()
    return sdf > clearance, sdf, (float(x0), float(y0)), (h, w)


def _nearest_cells(trav: np.ndarray) -> np.ndarray:
    """``[h*w]`` flat index of the nearest ``trav`` cell of every cell (itself if traversable)."""
    _, (rows, cols) = ndimage.distance_transform_edt(~trav, return_indices=True)
    return (rows * trav.shape[1] + cols).ravel().astype(np.int64)


def _farthest_points(
    cell_idx: np.ndarray,
    centres: np.ndarray,
    chosen: list[int],
    k: int,
    seed: int,
    origin: tuple[float, float],
    w: int,
    resolution: float,
) -> list[int]:
    """Extend ``chosen`` (flat cells of a grid ``w`` cells wide, any traversable cell) to ``k``
    cells by Euclidean farthest-point sampling among ``cell_idx`` (centres ``[n, 2]``, m)."""
    chosen = list(chosen)
    if not chosen:
        chosen.append(int(cell_idx[np.random.default_rng(seed).integers(len(cell_idx))]))
    cells = np.asarray(chosen)
    chosen_xy = np.stack(
        [origin[0] + (cells % w + 0.5) * resolution, origin[1] + (cells // w + 0.5) * resolution], 1
    )
    d2 = np.full(len(cell_idx), np.inf)
    for xy in chosen_xy:
        d2 = np.minimum(d2, ((centres - xy) ** 2).sum(1))
    while len(chosen) < min(k, len(cell_idx)):
        i = int(np.argmax(d2))
        chosen.append(int(cell_idx[i]))
        d2 = np.minimum(d2, ((centres - centres[i]) ** 2).sum(1))
    return chosen


def _neighbour_pairs(trav: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edges ``(src, dst, length_in_cells)`` of the 8-connected grid; no corner cutting."""
    h, w = trav.shape
    idx = np.arange(h * w).reshape(h, w)
    pad = np.pad(trav, 1)
    src, dst, lens = [], [], []
    for dr, dc in _MOVES:
        ok = trav & pad[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        if dr and dc:  # a diagonal needs both side cells free
            ok &= pad[1 + dr : 1 + dr + h, 1 : 1 + w] & pad[1 : 1 + h, 1 + dc : 1 + dc + w]
        s = idx[ok]
        src.append(s)
        dst.append(s + dr * w + dc)
        lens.append(np.full(len(s), math.hypot(dr, dc)))
    return np.concatenate(src), np.concatenate(dst), np.concatenate(lens)


def _dijkstra_fields(
    trav: np.ndarray, factor: np.ndarray, resolution: float, goal_cells: list[int]
) -> np.ndarray:
    """``[K, h*w]`` least path costs from every cell to each goal cell: an edge costs its length
    (m) times the mean of its end cells' ``factor``."""
    n = trav.size
    src, dst, lens = _neighbour_pairs(trav)
    f = factor.ravel()
    weights = lens * resolution * 0.5 * (f[src] + f[dst])
    graph = coo_matrix((weights, (src, dst)), shape=(n, n)).tocsr()
    return dijkstra(graph, directed=True, indices=np.asarray(goal_cells))


def _descent(
    cost: np.ndarray, trav: np.ndarray, factor: np.ndarray, resolution: float
) -> np.ndarray:
    """``[K, h*w]`` next cell on a least-cost path: argmin over neighbours of ``c(n) + w(c, n)``."""
    k = cost.shape[0]
    h, w = trav.shape
    grid = cost.reshape(k, h, w)
    pad = np.pad(grid, ((0, 0), (1, 1), (1, 1)), constant_values=np.inf)
    fpad = np.pad(factor, 1, constant_values=np.inf)
    tpad = np.pad(trav, 1)
    idx = np.arange(h * w).reshape(h, w)
    best = np.full_like(grid, np.inf)
    nxt = np.broadcast_to(idx, (k, h, w)).copy()
    for dr, dc in _MOVES:
        edge = (
            math.hypot(dr, dc)
            * resolution
            * 0.5
            * (factor + fpad[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w])
        )
        cand = pad[:, 1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w] + edge
        if dr and dc:
            side = tpad[1 + dr : 1 + dr + h, 1 : 1 + w] & tpad[1 : 1 + h, 1 + dc : 1 + dc + w]
            cand = np.where(side, cand, np.inf)
        better = cand < best
        best = np.where(better, cand, best)
        nxt = np.where(better, idx + dr * w + dc, nxt)
    stay = (grid == 0) | ~np.isfinite(grid)  # goals and unreachable cells point to themselves
    nxt = np.where(stay, idx, nxt)
    return nxt.reshape(k, h * w).astype(np.int64)


def _path_lengths(
    next_cell: np.ndarray, cost: np.ndarray, shape: tuple[int, int], resolution: float
) -> np.ndarray:
    """``[K, h*w]`` metric length (m) of the descent path from each cell (inf if unreachable),
    summed by pointer doubling: after round ``j`` each cell holds the length of its next ``2^j``
    steps."""
    w = shape[1]
    idx = np.arange(next_cell.shape[1])
    step = np.hypot((next_cell % w) - (idx % w), (next_cell // w) - (idx // w)) * resolution
    acc, ptr = step, next_cell
    while True:
        nxt = np.take_along_axis(ptr, ptr, axis=1)
        acc = acc + np.take_along_axis(acc, ptr, axis=1)
        if np.array_equal(nxt, ptr):
            break
        ptr = nxt
    return np.where(np.isfinite(cost), acc, np.inf)
