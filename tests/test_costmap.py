"""Rolling cost-map: ROS inflation formula, OccupancyGrid scale, window geometry."""

from __future__ import annotations

import math

import numpy as np
import torch

from ptdrl.envs.navstack.costmap import (
    CostmapConfig,
    build_costmap,
    inflate,
    obstacle_distance_sq,
    to_occupancy_grid,
    to_occupancy_grid_uint8,
    window_origin,
)


def cfg(**kw) -> CostmapConfig:
    base = dict(
        size_cells=60,
        resolution=0.05,
        cost_scaling_factor=10.0,
        inscribed_radius=0.2,
        footprint_padding=0.0,
        obstacle_range=3.5,
        egocentric=False,
    )
    base.update(kw)
    return CostmapConfig(**base)


def ros_cost(d_cells: float, res: float, inscribed: float, inflation: float, k: float) -> int:
    """Hand-written ROS costmap_2d InflationLayer::computeCost with its propagation cut-off."""
    if d_cells > math.ceil(inflation / res - 1e-9):
        return 0
    if d_cells == 0:
        return 254
    if d_cells * res <= inscribed:
        return 253
    return int(252 * math.exp(-k * (d_cells * res - inscribed)))


def test_inflation_matches_ros_formula_at_sample_distances():
    c = cfg()
    obstacles = torch.zeros(3, 60, 60, dtype=torch.bool)
    obstacles[:, 30, 30] = True
    radii = [0.15, 0.42, 0.60]  # 0.15 < inscribed: ROS stops at ceil(0.15 / 0.05) = 3 cells
    costs = inflate(obstacles, torch.tensor(radii), c)
    for b, r in enumerate(radii):
        for dy, dx in [
            (0, 0),
            (0, 1),
            (1, 1),
            (0, 4),
            (3, 4),
            (0, 5),
            (5, 5),
            (0, 8),
            (6, 6),
            (0, 9),
            (0, 12),
            (7, 10),
            (0, 13),
        ]:
            d = math.hypot(dx, dy)
            expect = ros_cost(d, 0.05, 0.2, r, 10.0)
            assert int(costs[b, 30 + dy, 30 + dx]) == expect, (r, dx, dy)
    # A hand value: 0.3 m from an obstacle, inscribed 0.2, k = 10: floor(252 * e^-1) = 92.
    assert int(costs[1, 30, 36]) == 92


def test_inflation_equals_brute_force_on_random_obstacles():
    rng = np.random.default_rng(0)
    obstacles = torch.tensor(rng.random((4, 60, 60)) < 0.01)
    radii = [0.3, 0.42, 0.55, 0.6]
    costs = inflate(obstacles, torch.tensor(radii), cfg()).numpy()
    yy, xx = np.mgrid[0:60, 0:60]
    for b in range(4):
        oy, ox = np.nonzero(obstacles[b].numpy())
        d = np.sqrt((yy[..., None] - oy) ** 2 + (xx[..., None] - ox) ** 2).min(-1)
        expect = np.vectorize(lambda v, r=radii[b]: ros_cost(v, 0.05, 0.2, r, 10.0))(d)
        assert (costs[b] == expect).all()


def test_obstacle_distance_equals_brute_force():
    # Exact squared cell distances up to max_cells^2, only "larger" beyond (the contract).
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:60, 0:60]
    for density, max_cells in ((0.002, 12), (0.01, 5), (0.05, 1), (0.3, 20), (0.0, 8)):
        obstacles = rng.random((3, 60, 60)) < density
        got = obstacle_distance_sq(torch.tensor(obstacles), max_cells).numpy().astype(int)
        for b in range(3):
            oy, ox = np.nonzero(obstacles[b])
            if len(oy) == 0:
                assert (got[b] > max_cells**2).all()
                continue
            ref = ((yy[..., None] - oy) ** 2 + (xx[..., None] - ox) ** 2).min(-1)
            near = ref <= max_cells**2
            assert (got[b][near] == ref[near]).all(), (density, max_cells)
            assert (got[b][~near] > max_cells**2).all()


def test_uint8_occupancy_is_the_ros_table_with_unknown_as_0():
    costs = torch.arange(256, dtype=torch.uint8)
    ref = np.array([max(int(v), 0) for v in to_occupancy_grid(costs).tolist()])
    got = to_occupancy_grid_uint8(costs)
    assert got.dtype == torch.uint8 and np.array_equal(got.numpy(), ref)
    assert int(got[255]) == 0 and int(got[254]) == 100 and int(got[253]) == 99
    assert to_occupancy_grid_uint8(costs.reshape(16, 16)).shape == (16, 16)


def test_occupancy_grid_translation_is_rosS_table():
    costs = torch.tensor([0, 1, 128, 252, 253, 254, 255], dtype=torch.uint8)
    # ROS costmap_2d_publisher: 1 + 97 * (cost - 1) / 251 (integer), 253 -> 99, 254 -> 100.
    assert to_occupancy_grid(costs).tolist() == [0, 1, 50, 98, 99, 100, -1]


def test_world_aligned_window_snaps_to_grid_and_marks_hits():
    c = cfg()
    robot = torch.tensor([[1.012, 2.037]])
    origin = window_origin(robot, c)
    assert torch.allclose(origin, torch.tensor([[-0.5, 0.5]]), atol=1e-5)
    # One beam straight ahead (+x) hitting at 1.0 m: the cell of (2.012, 2.037).
    cmap = build_costmap(
        robot,
        torch.zeros(1),
        torch.tensor([[1.0, 3.5]]),
        torch.tensor([0.0, math.pi]),
        3.5,
        torch.tensor([0.42]),
        c,
    )
    row, col = math.floor((2.037 - 0.5) / 0.05), math.floor((2.012 + 0.5) / 0.05)
    assert int(cmap.costs[0, row, col]) == 254
    assert int((cmap.costs == 254).sum()) == 1  # the max-range beam marks nothing


def test_egocentric_window_rotates_with_heading():
    c = cfg(egocentric=True)
    costs = []
    for heading in (0.0, 1.0, -2.3):
        robot = torch.tensor([[3.0, -1.0]])
        # A hit 1 m straight ahead, whatever the heading.
        cmap = build_costmap(
            robot,
            torch.tensor([heading]),
            torch.tensor([[1.0]]),
            torch.tensor([0.0]),
            3.5,
            torch.tensor([0.42]),
            c,
        )
        costs.append(cmap.costs[0])
        centres = cmap.cell_centers_world()[0]
        r, col = (cmap.costs[0] == 254).nonzero()[0].tolist()
        hit = torch.tensor([3.0 + math.cos(heading), -1.0 + math.sin(heading)])
        assert (centres[r, col] - hit).norm() < 0.05
    assert torch.equal(costs[0], costs[1]) and torch.equal(costs[0], costs[2])


def test_bigger_inflation_radius_inflates_more_cells():
    c = cfg()
    obstacles = torch.zeros(2, 60, 60, dtype=torch.bool)
    obstacles[:, 20:40, 30] = True
    costs = inflate(obstacles, torch.tensor([0.2, 0.6]), c)
    assert (costs[1] > 0).sum() > (costs[0] > 0).sum()
    assert torch.equal(costs[0] >= 253, costs[1] >= 253)  # inscribed zone does not depend on it
