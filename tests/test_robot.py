"""Robot kinematics, acceleration limits and collision detection."""

from __future__ import annotations

import math

import numpy as np
import torch

from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.robot import (
    RobotConfig,
    disk_hits_disks,
    disk_hits_map,
    integrate_unicycle,
    limit_command,
)


def test_arc_integration_matches_fine_euler_reference():
    pos = torch.tensor([[1.0, -2.0], [0.0, 0.0], [3.0, 1.0]])
    heading = torch.tensor([0.3, -1.2, 2.0])
    v = torch.tensor([0.8, 1.5, 0.4])
    w = torch.tensor([1.1, 0.0, -2.5])
    got_p, got_h = integrate_unicycle(pos, heading, v, w, 0.7)
    p, h = pos.double().clone(), heading.double().clone()
    n = 20000
    for _ in range(n):
        p = p + (0.7 / n) * v[:, None].double() * torch.stack([h.cos(), h.sin()], -1)
        h = h + (0.7 / n) * w.double()
    assert torch.allclose(got_p.double(), p, atol=1e-4)
    assert torch.allclose(
        torch.atan2(got_h.sin(), got_h.cos()).double(), torch.atan2(h.sin(), h.cos()), atol=1e-4
    )


def test_acceleration_limits():
    cfg = RobotConfig(
        radius=0.2, acc_lim_x=2.5, acc_lim_theta=3.2, collision_substeps=1, standing_speed=0.05
    )
    v, w = limit_command(
        torch.tensor([0.0, 1.0]),
        torch.tensor([0.0, 0.5]),
        torch.tensor([1.5, 0.0]),
        torch.tensor([-3.0, 0.52]),
        cfg,
        0.1,
    )
    assert torch.allclose(v, torch.tensor([0.25, 0.75]))
    assert torch.allclose(w, torch.tensor([-0.32, 0.52]))


def test_robot_driven_at_a_thin_wall_collides_before_passing_through(world_cfg):
    from ptdrl.envs.world.build import build_world

    occ = np.zeros((100, 200), bool)
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = True, True, True, True
    occ[:, 100] = True  # one-cell wall at x in [5.0, 5.05)
    places = {"a": (2.0, 2.5), "b": (4.0, 4.0)}
    m = OccupancyMap.from_occupancy(occ, 0.05, (0.0, 0.0), "wall", places)
    mcfg = dict(world_cfg["map"], num_goals=2, route_min_length=1.0)
    crowd = dict(world_cfg["crowd"], num_humans=0)
    world = build_world(mcfg, crowd, world_cfg["robot"], world_cfg["lidar"], 3, occ_map=m)
    world.robot.pos[:] = torch.tensor([[3.5, 1.0], [3.5, 2.5], [3.0, 4.0]])
    world.robot.heading[:] = torch.tensor([0.0, 0.0, 0.3])
    radius = world.robot_cfg.radius
    reported = torch.zeros(3, dtype=torch.bool)
    for _ in range(40):
        world.step(torch.full((3,), 1.59), torch.zeros(3), 0.1)
        x = world.robot.pos[:, 0]
        # Never through: the disk's front stays at the wall until the collision is reported.
        assert torch.all(x < 5.0), x
        reported |= world.collided
        assert torch.all(reported | (x + radius < 5.0 + 1e-3))
    assert torch.all(world.collided)
    assert torch.all(world.robot.v == 0)
    # Where it stopped, the disk overlaps the wall, i.e. the report is not premature either.
    assert torch.all(5.0 - world.robot.pos[:, 0] < radius + 0.2)


def test_disk_collisions():
    occ = np.zeros((40, 40), bool)
    occ[:, 20] = True  # wall at x in [1.0, 1.05)
    m = OccupancyMap.from_occupancy(occ, 0.05, (0.0, 0.0))
    pts = torch.tensor([[0.70, 1.0], [0.85, 1.0], [1.30, 1.0], [1.20, 1.0]])
    assert disk_hits_map(m, pts, 0.2).tolist() == [False, True, False, True]
    humans = torch.tensor([[[1.0, 1.0]], [[1.0, 1.0]]])
    hr = torch.tensor([[0.25], [0.25]])
    pos = torch.tensor([[1.0, 1.44], [1.0, 1.46]])
    assert disk_hits_disks(pos, 0.2, humans, hr).tolist() == [True, False]
    assert math.isclose(0.2 + 0.25, 0.45)
