"""Global planner, geodesic fields and route sampling against independent references."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
import torch
from conftest import box_map
from scipy import ndimage

from ptdrl.envs.navstack.costmap import INSCRIBED, CostmapConfig, build_costmap
from ptdrl.envs.navstack.dwa import reachable_from
from ptdrl.envs.navstack.global_planner import local_goal, plan_paths, update_progress
from ptdrl.envs.world.geodesic import build_goal_fields
from ptdrl.envs.world.maps import MapError, OccupancyMap


def reference_shortest(
    free: np.ndarray, res: float, start: tuple[int, int], goal: tuple[int, int]
) -> float:
    """Plain heapq Dijkstra on an 8-connected grid (no corner cutting), lengths in m."""
    h, w = free.shape
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if (r, c) == goal:
            return d
        if d > dist[(r, c)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if not (dr or dc):
                    continue
                nr, nc = r + dr, c + dc
                if not (0 <= nr < h and 0 <= nc < w and free[nr, nc]):
                    continue
                if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                    continue
                nd = d + res * math.hypot(dr, dc)
                if nd < dist.get((nr, nc), math.inf):
                    dist[(nr, nc)] = nd
                    heapq.heappush(heap, (nd, (nr, nc)))
    return math.inf


def to_cell(m: OccupancyMap, xy: list[float]) -> tuple[int, int]:
    return (
        int((xy[1] - m.origin[1]) / m.resolution),
        int((xy[0] - m.origin[0]) / m.resolution),
    )


def maze() -> OccupancyMap:
    occ = np.zeros((200, 240), bool)  # 12 m x 10 m at 0.05
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = True, True, True, True
    occ[:150, 60:63] = True
    occ[50:, 120:123] = True
    occ[:150, 180:183] = True
    occ[90:110, 20:50] = True  # a block
    return OccupancyMap.from_occupancy(
        occ, 0.05, (0.0, 0.0), "maze", {"left": (0.8, 1.0), "right": (11.2, 1.0)}
    )


@pytest.mark.parametrize("wall_cost", [False, True])
def test_paths_are_collision_free_and_near_shortest(world_cfg, wall_cost):
    m = maze()
    mc = world_cfg["map"]
    extra = {}
    if wall_cost:  # the configured planner, which keeps away from walls
        extra = dict(
            wall_cost_distance=mc["wall_cost_distance"],
            wall_cost_weight=mc["wall_cost_weight"],
            start_clearance=mc["start_clearance"],
        )
    fields = build_goal_fields(m, clearance=0.2, num_goals=6, **extra)
    g = torch.Generator().manual_seed(0)
    start, goal = fields.sample_routes(6, 5.0, g)
    plan = plan_paths(fields, goal, start)
    # The robot's disk never touches the map along the path (dense check between points).
    for b in range(6):
        pts = plan.points[b, : int(plan.lengths[b])]
        seg = torch.linspace(0, 1, 11)[:, None, None]
        dense = (pts[:-1][None] * (1 - seg) + pts[1:][None] * seg).reshape(-1, 2)
        sdf, _ = m.distance(dense)
        assert float(sdf.min()) > 0.2
        assert torch.allclose(pts[-1], fields.goals[goal[b]])
        length = float((pts[1:] - pts[:-1]).norm(dim=-1).sum())
        # Independent reference at the simulation resolution on the same inflated free space.
        free = (m.signed_distance > 0.2).numpy()
        ref = reference_shortest(
            free, m.resolution, to_cell(m, pts[0].tolist()), to_cell(m, pts[-1].tolist())
        )
        assert length <= 1.1 * ref, (length, ref)
        assert length >= 0.9 * ref
        # The field's distance is the path's length.
        assert abs(float(fields.distance_to_goal(goal[b : b + 1], pts[:1])) - length) < 1e-3


def test_route_sampling_respects_min_length_and_clearance():
    m = maze()
    fields = build_goal_fields(m, clearance=0.2, num_goals=8)
    start, goal = fields.sample_routes(200, 8.0, torch.Generator().manual_seed(3))
    assert float(fields.distance_to_goal(goal, start).min()) >= 8.0
    sdf, _ = m.distance(start)
    assert float(sdf.min()) > 0.2
    assert len(set(goal.tolist())) > 1


def test_route_that_cannot_be_sampled_is_a_clear_error():
    _, m = box_map(4.0, 3.0)
    fields = build_goal_fields(m, clearance=0.2, num_goals=4)
    with pytest.raises(MapError, match=r"box: a route cannot be sampled.*route_min_length"):
        fields.sample_routes(1, 15.0, torch.Generator())


def test_map_without_room_for_the_robot_is_a_clear_error():
    occ = np.ones((20, 20), bool)
    occ[10, 5:15] = False  # a one-cell slit: free, but narrower than the robot
    m = OccupancyMap.from_occupancy(occ, 0.05, (0.0, 0.0), "slit.yaml")
    with pytest.raises(MapError, match=r"slit.yaml: no free space .*clearance"):
        build_goal_fields(m, clearance=0.2)


def _corridor_plan():
    """A 12 m x 4 m box, a global path from x = 1 to x = 11 m along y = 2 m, the robot at
    (3, 2) m with its progress on the path, and a 3 m local cost-map configuration."""
    _, m = box_map(12.0, 4.0, places={"w": (1.0, 2.0), "e": (11.0, 2.0)})
    fields = build_goal_fields(m, clearance=0.2, num_goals=2)
    plan = plan_paths(fields, torch.tensor([1]), torch.tensor([[1.0, 2.0]]))
    robot = torch.tensor([[3.0, 2.0]])
    plan.progress = update_progress(plan, robot, horizon=100)
    cfg = CostmapConfig(60, 0.05, 10.0, 0.2, 0.035, 3.5, False)
    return plan, robot, cfg


def test_local_goal_is_the_furthest_path_point_inside_the_window():
    plan, robot, cfg = _corridor_plan()
    cmap = build_costmap(
        robot,
        torch.zeros(1),
        torch.full((1, 8), 3.5),
        torch.zeros(8),
        3.5,
        torch.tensor([0.42]),
        cfg,
    )
    goal = local_goal(plan, cmap)
    # Straight path along y = 2: the window spans x in [1.5, 4.5); one cell of margin.
    assert 4.3 <= float(goal[0, 0]) <= 4.45 and abs(float(goal[0, 1]) - 2.0) < 0.1
    assert abs(float(plan.points[0, plan.progress[0], 0]) - 3.0) < 0.1


def test_free_local_goal_backs_off_from_a_person_on_the_path():
    """A lidar hit on the path at x = 4.3 m (cell centre 4.325): cells within the inscribed zone
    (0.2 + 0.035 m of their centres) are blocked, so the first free cell centre is 4.075 and a
    free local goal lies below x = 4.1; ROS's local goal stays at the window's edge, inside the
    zone. With nothing on the path, both agree; with every point blocked, nothing changes."""
    plan, robot, cfg = _corridor_plan()

    def cmap_with_hit(rng: float):
        ranges = torch.full((1, 8), 3.5)
        ranges[0, 0] = rng
        return build_costmap(
            robot, torch.zeros(1), ranges, torch.zeros(8), 3.5, torch.tensor([0.42]), cfg
        )

    blocked = cmap_with_hit(1.3)
    ros, free = local_goal(plan, blocked), local_goal(plan, blocked, free=True)
    assert 4.3 <= float(ros[0, 0]) <= 4.45
    assert 3.9 <= float(free[0, 0]) < 4.1 and abs(float(free[0, 1]) - 2.0) < 0.1
    clear = cmap_with_hit(3.5)
    assert torch.equal(local_goal(plan, clear), local_goal(plan, clear, free=True))
    everywhere = cmap_with_hit(3.5)
    everywhere.costs.fill_(254)
    assert torch.equal(local_goal(plan, everywhere), local_goal(plan, everywhere, free=True))


def test_reachable_local_goal_stops_short_of_people_that_close_the_way():
    """People across the corridor 1 m ahead (an inscribed band across the window at x in
    [4.0, 4.2) m): the free local goal is the free path point beyond them, which the robot cannot
    reach; the reachable one is the last path point before the band. Reachability is checked
    against scipy's connected components of the free cells."""
    plan, robot, cfg = _corridor_plan()
    ranges = torch.full((1, 8), 3.5)
    cmap = build_costmap(
        robot, torch.zeros(1), ranges, torch.zeros(8), 3.5, torch.tensor([0.42]), cfg
    )
    x0 = float(cmap.origin[0, 0])
    band = slice(round((4.0 - x0) / 0.05), round((4.2 - x0) / 0.05))
    cmap.costs[0, :, band] = INSCRIBED
    reach = reachable_from(cmap, robot, 5, 8)
    labels, _ = ndimage.label((cmap.costs[0] < INSCRIBED).numpy())  # 4-connected
    row, col = (int(v) for v in cmap.world_to_window(robot[:, None])[0, 0].floor().flip(0))
    assert np.array_equal(reach[0].numpy(), labels == labels[row, col])
    assert torch.equal(reachable_from(cmap, robot, 5, 8, torch.tensor([True])), reach)
    assert bool(reachable_from(cmap, robot, 5, 8, torch.tensor([False])).all())  # not computed
    free = local_goal(plan, cmap, free=True)
    near = local_goal(
        plan, cmap, free=True, reachable=lambda m: reachable_from(cmap, robot, 5, 8, m)
    )
    assert float(free[0, 0]) > 4.2
    assert 3.8 <= float(near[0, 0]) < 4.0 and abs(float(near[0, 1]) - 2.0) < 0.1
    # with the way open, the two agree
    cmap.costs[0, :, band] = 0
    open_reach = reachable_from(cmap, robot, 5, 8)
    assert bool(open_reach[0].all())
    assert torch.equal(
        local_goal(plan, cmap, free=True, reachable=open_reach), local_goal(plan, cmap, free=True)
    )


def test_procedural_hospital_routes_are_long_enough(hospital):
    m, fields = hospital  # plan_fields(m, the hospital's config, robot radius 0.2 m)
    start, goal = fields.sample_routes(64, 15.0, torch.Generator().manual_seed(0))
    plan = plan_paths(fields, goal, start)
    lengths = ((plan.points[:, 1:] - plan.points[:, :-1]).norm(dim=-1)).sum(1)
    assert float(lengths.min()) >= 15.0 - 1e-3
    assert len(set(fields.goal_names) & set(m.places)) >= 10  # named rooms are goals


def test_a_room_joined_only_through_a_diagonal_gap_gets_no_goal():
    """Two rooms whose free cells touch only corner to corner: the planner (no corner cutting)
    cannot pass, so goals and routes lie in the larger room alone and every goal can be reached
    from every traversable cell (the goal fields are finite on the whole component)."""
    occ = np.ones((60, 60), dtype=bool)
    occ[1:29, 1:29] = False  # room A, 2.8 m square
    occ[29:46, 29:46] = False  # room B, 1.7 m square: its corner cell touches A's diagonally
    m = OccupancyMap.from_occupancy(occ, 0.1, (0.0, 0.0), "diagonal rooms")
    fields = build_goal_fields(m, clearance=0.01, resolution=0.1, num_goals=6)
    goals = fields.goals.numpy()
    assert (goals < 2.9).all(), f"a goal lies in the room that cannot be reached: {goals}"
    assert fields.traversable.numpy()[30:45, 30:45].sum() == 0
    reach = fields.distance[:, fields.traversable.reshape(-1)]
    assert bool(torch.isfinite(reach).all())


def test_an_unknown_local_goal_is_refused_where_the_dwa_is_configured():
    from ptdrl.config import bind, compose_config
    from ptdrl.envs.navstack.dwa import DWAConfig

    dwa = compose_config("nav")["dwa"]
    assert bind(DWAConfig, dwa, "dwa").local_goal in ("path", "free", "reachable")
    with pytest.raises(ValueError, match=r"dwa\.local_goal must be one of .*got 'nearest'"):
        bind(DWAConfig, dwa | {"local_goal": "nearest"}, "dwa")
