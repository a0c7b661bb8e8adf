"""Social-force crowd: passing, wall safety, starting from rest, wheelchairs."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import torch
from conftest import box_map, compose_config, corridor_map

from ptdrl.config import bind
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.envs.world.crowd import Crowd, CrowdConfig, CrowdState
from ptdrl.envs.world.geodesic import build_goal_fields


def two_humans(crowd: Crowd, y0: float, y1: float, length: float) -> CrowdState:
    pos = torch.tensor([[[1.5, y0], [length - 1.5, y1]]])
    return CrowdState(
        pos=pos,
        vel=torch.zeros(1, 2, 2),
        radius=torch.full((1, 2), 0.25),
        pref_speed=torch.full((1, 2), 1.1),
        goal=torch.tensor([[1, 0]]),  # walk to the far end
        slow_time=torch.zeros(1, 2),
        is_wheelchair=torch.zeros(1, 2, dtype=torch.bool),
    )


def test_head_on_humans_pass_without_overlapping(world_cfg):
    base = bind(CrowdConfig, world_cfg["crowd"], "crowd")
    # The social force alone must do it: no overlap resolution, a little noise to break symmetry.
    c = dataclasses.replace(base, num_humans=2, resolve_overlaps=False, arrival_distance=0.2)
    occ = corridor_map()
    fields = build_goal_fields(occ, clearance=0.2, num_goals=2)
    assert fields.goal_names == ["west", "east"]
    crowd = Crowd(c, occ, fields)
    mid = occ.size_m[1] / 2
    for offset in (0.0, 0.05, 0.2):
        s = two_humans(crowd, mid, mid + offset, 14.0)
        g = torch.Generator().manual_seed(1)
        far = torch.tensor([[100.0, 100.0]])
        min_gap, passed = np.inf, False
        for _ in range(200):
            crowd.step(s, 0.1, far, torch.zeros(1, 2), 0.2, g)
            gap = float((s.pos[0, 0] - s.pos[0, 1]).norm()) - 0.5
            min_gap = min(min_gap, gap)
            passed |= bool(s.pos[0, 0, 0] > 11.0) and bool(s.pos[0, 1, 0] < 3.0)
        assert min_gap > 0.0, f"offset {offset}: bodies overlapped (gap {min_gap:.3f} m)"
        assert passed, f"offset {offset}: they did not get past each other"


def test_humans_start_from_rest_and_walk(world_cfg):
    c = bind(CrowdConfig, world_cfg["crowd"], "crowd")
    _, occ = box_map(12.0, 8.0)
    fields = build_goal_fields(occ, clearance=0.2, num_goals=8)
    crowd = Crowd(dataclasses.replace(c, num_humans=10), occ, fields)
    g = torch.Generator().manual_seed(0)
    s = crowd.sample(4, torch.tensor([[6.0, 4.0]] * 4), g)
    assert torch.all(s.vel == 0)
    for _ in range(20):
        crowd.step(s, 0.1, torch.tensor([[50.0, 50.0]] * 4), torch.zeros(4, 2), 0.2, g)
    speed = s.vel.norm(dim=-1)
    assert float(speed.median()) > 0.5 * float(c.speed_mean)


def humans_in_walls(steps: int = 1_250) -> dict:
    """64 humans in each of 8 envs of the default map walk ``steps`` steps: the deepest body
    penetration of a wall (m, negative inside), whether a centre ever was in a wall cell, and
    the median distance walked (~10 s)."""
    world_cfg = compose_config("world")
    occ = load_map(world_cfg["map"])
    fields = plan_fields(occ, world_cfg["map"], world_cfg["robot"]["radius"])
    c = bind(CrowdConfig, world_cfg["crowd"], "crowd")
    crowd = Crowd(dataclasses.replace(c, num_humans=64), occ, fields)
    g = torch.Generator().manual_seed(0)
    b = 8
    robot = fields.goals[:1].expand(b, 2).clone()
    s = crowd.sample(b, robot, g)
    worst, inside = np.inf, False
    start = s.pos.clone()
    for _ in range(steps):
        crowd.step(s, 0.1, robot, torch.zeros(b, 2), 0.2, g)
        sdf, _ = occ.distance(s.pos)
        worst = min(worst, float((sdf - s.radius).min()))
        inside = inside or bool(occ.is_occupied(s.pos).any())
    walked = float((s.pos - start).norm(dim=-1).median())
    return {"worst": worst, "inside": inside, "walked": walked, "resolution": occ.resolution}


@pytest.mark.slow
@pytest.mark.long  # (~10 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_64_humans_never_enter_a_wall_in_8_envs_x_1250_steps():
    """64 humans in each of 8 envs walk 1,250 steps (2 min at 10 Hz): the 640,000 human-steps
    of 10,000 steps of one env, in an eighth of the Python loop's iterations."""
    r = humans_in_walls()
    # Bodies may touch a wall (to the distance field's accuracy) but never penetrate it; the
    # check of every step's centres (the old test checked the last step's only).
    assert r["worst"] > -0.5 * r["resolution"], f"a human entered a wall by {-r['worst']:.3f} m"
    assert not r["inside"]
    assert r["walked"] > 2.0  # they did walk around


def test_wheelchairs_are_bigger_and_slower(world_cfg):
    c = bind(CrowdConfig, world_cfg["crowd"], "crowd")
    c = dataclasses.replace(c, num_humans=64, wheelchair_fraction=0.25)
    _, occ = box_map(20.0, 20.0)
    crowd = Crowd(c, occ, build_goal_fields(occ, clearance=0.2, num_goals=8))
    s = crowd.sample(8, torch.zeros(8, 2), torch.Generator().manual_seed(0))
    wc = s.is_wheelchair
    assert 0.15 < float(wc.float().mean()) < 0.35
    assert torch.all(s.radius[wc] == c.wheelchair_radius) and torch.all(s.radius[~wc] == c.radius)
    assert float(s.pref_speed[wc].max()) < float(s.pref_speed[~wc].mean())


def test_humans_keep_away_from_the_robot(world_cfg):
    """A human walking at a robot standing in a corridor deviates around it (the robot
    repels like a person) instead of walking through."""
    c = bind(CrowdConfig, world_cfg["crowd"], "crowd")
    c = dataclasses.replace(c, num_humans=1, resolve_overlaps=False)
    occ = corridor_map(width=2.5)
    crowd = Crowd(c, occ, build_goal_fields(occ, clearance=0.2, num_goals=2))
    mid = occ.size_m[1] / 2
    s = two_humans(crowd, mid, mid, 14.0)
    s = CrowdState(*(getattr(s, f.name)[:, :1] for f in dataclasses.fields(CrowdState)))
    robot = torch.tensor([[7.0, mid]])
    g = torch.Generator().manual_seed(0)
    gaps, passed = [], False
    for _ in range(200):
        crowd.step(s, 0.1, robot, torch.zeros(1, 2), 0.2, g)
        gaps.append(float((s.pos[0, 0] - robot[0]).norm()) - 0.45)
        passed |= bool(s.pos[0, 0, 0] > 11.0)
    assert min(gaps) > 0.0 and passed


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"radius": 0.0}, "crowd.radius must be > 0, got 0.0"),
        ({"wheelchair_radius": float("nan")}, "crowd.wheelchair_radius must be a finite number"),
        (
            {"speed_min": 2.0, "speed_max": 1.0},
            "speed_min must be in [0, crowd.speed_max = 1.0], got 2.0",
        ),
        ({"robot_distance_scale": 0.5}, "crowd.robot_distance_scale must be >= 1"),
        ({"robot_clearance": -0.1}, "crowd.robot_clearance must be >= 0 m, got -0.1"),
        ({"robot_factor": float("nan")}, "crowd.robot_factor must be a finite number, got nan"),
        ({"robot_factor": -1.0}, "crowd.robot_factor must be >= 0"),
    ],
)
def test_bad_crowd_values_are_named(world_cfg, override, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        bind(CrowdConfig, dict(world_cfg["crowd"], **override), "crowd")


def test_a_crowd_denser_than_max_density_is_refused(world_cfg):
    """A 12 m x 8 m room: about 75 m² of walkable floor, so 1 person/m² allows ~75, not 3,000."""
    c = bind(CrowdConfig, world_cfg["crowd"], "crowd")
    _, occ = box_map(12.0, 8.0)
    fields = build_goal_fields(occ, clearance=0.2, num_goals=8)
    floor = float(fields.traversable.sum()) * fields.resolution**2
    assert 60.0 < floor < 96.0
    Crowd(dataclasses.replace(c, num_humans=int(floor) - 1), occ, fields)
    with pytest.raises(ValueError, match=r"crowd\.num_humans=3000 on .*crowd\.max_density=1\.0"):
        Crowd(dataclasses.replace(c, num_humans=3000), occ, fields)
