"""People and the robot: nobody walks into a robot, a slow robot touches fewer people per metre
than a fast one, a standing robot gets at least a standing person's berth, and every contact is
booked to whoever moved (issue 15)."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import corridor_map

from ptdrl.config import bind
from ptdrl.envs.world.build import build_world
from ptdrl.envs.world.crowd import Crowd, CrowdConfig, CrowdState
from ptdrl.envs.world.geodesic import build_goal_fields
from ptdrl.envs.world.world import COLLISION_KINDS

ROBOT_RADIUS = 0.2


def corridor_crowd(
    world_cfg, width: float, length: float, compile: bool = False, **overrides
) -> tuple[Crowd, float]:
    """A crowd walking between the two ends of a corridor along x: (crowd, centre line y)."""
    occ = corridor_map(width=width, length=length)
    fields = build_goal_fields(occ, clearance=0.2, num_goals=2)
    cfg = dataclasses.replace(bind(CrowdConfig, world_cfg["crowd"], "crowd"), **overrides)
    return Crowd(cfg, occ, fields, compile=compile), occ.size_m[1] / 2


def gaps_to_robot(state: CrowdState, robot: torch.Tensor) -> torch.Tensor:
    """Body-to-body gap (m) ``[B, H]`` between every human and the robot at ``robot [B, 2]``."""
    return (state.pos - robot[:, None]).norm(dim=-1) - state.radius - ROBOT_RADIUS


def standing_robot_in_a_corridor(world_cfg, steps: int = 10_000) -> dict:
    """20 people (a fifth in wheelchairs) walk both ways along a 2 m x 30 m corridor past a robot
    standing in its middle, in each of two crowds, for ``steps`` steps of 0.1 s (the crowd's
    motion compiled: ~3x faster over 10,000 steps, bit for bit the same model up to rounding).
    The smallest body-to-body gap to the robot (m), the crossings of the robot's x, and whether
    both kinds of people walked."""
    crowd, mid = corridor_crowd(
        world_cfg, width=2.0, length=30.0, num_humans=20, wheelchair_fraction=0.2, compile=True
    )
    g = torch.Generator().manual_seed(0)
    robot = torch.tensor([[15.0, mid], [15.0, mid]])
    s = crowd.sample(2, robot, g)
    both_kinds = bool(s.is_wheelchair.any()) and bool((~s.is_wheelchair).any())
    side = s.pos[..., 0] > 15.0
    crossings, worst = 0, float("inf")
    for _ in range(steps):
        crowd.step(s, 0.1, robot, torch.zeros(2, 2), ROBOT_RADIUS, g)
        worst = min(worst, float(gaps_to_robot(s, robot).min()))
        now = s.pos[..., 0] > 15.0
        crossings += int((now != side).sum())
        side = now
    return {"worst_gap": worst, "crossings": crossings, "both_kinds": both_kinds}


@pytest.mark.slow
@pytest.mark.long  # (~11 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_twenty_people_pass_a_standing_robot_in_a_2m_corridor_for_10000_steps(world_cfg):
    """Both directions, wheelchairs included: not one contact with the robot in 10,000 steps
    (1,000 s at 10 Hz) of each of two crowds."""
    run = standing_robot_in_a_corridor(world_cfg)
    assert run["both_kinds"]
    assert run["worst_gap"] >= 0.0, f"a person touched the standing robot: {run}"
    assert run["crossings"] >= 40, f"people did not walk past the robot: {run}"


def _contacts_per_metre(world_cfg, speed: float, seeds: int = 8, steps: int = 600) -> float:
    """A robot shuttling along a 3 m wide corridor at ``speed`` m/s among 20 people; the world's
    order per step: the robot moves (contacts it makes), then the crowd (contacts people make).
    New contacts (a gap that turns negative) per metre driven, over ``seeds`` crowds."""
    crowd, mid = corridor_crowd(world_cfg, width=3.0, length=30.0, num_humans=20)
    g = torch.Generator().manual_seed(7)
    robot = torch.tensor([[4.0, mid]]).repeat(seeds, 1)
    s = crowd.sample(seeds, robot, g)
    heading = torch.ones(seeds)  # +1 east, -1 west
    touching = torch.zeros(seeds, 20, dtype=torch.bool)
    contacts = 0
    for _ in range(steps):
        heading = torch.where(
            robot[:, 0] > 26.0, -1.0, torch.where(robot[:, 0] < 4.0, 1.0, heading)
        )
        vel = torch.stack([speed * heading, torch.zeros(seeds)], -1)
        for move in ("robot", "crowd"):
            if move == "robot":
                robot = robot + 0.1 * vel
            else:
                crowd.step(s, 0.1, robot, vel, ROBOT_RADIUS, g)
            now = gaps_to_robot(s, robot) < 0
            contacts += int((now & ~touching).sum())
            touching = now
    return contacts / (speed * 0.1 * steps * seeds)


@pytest.mark.slow
@pytest.mark.long  # (~10-19 s: after the suite, .ci/run)
def test_a_slow_robot_touches_fewer_people_per_metre_than_a_fast_one(world_cfg):
    slow, fast = _contacts_per_metre(world_cfg, 0.15), _contacts_per_metre(world_cfg, 1.5)
    assert fast > 0.0, "the fast robot met nobody: the test shows nothing"
    assert slow < fast, f"contacts per metre: slow {slow:.4f}, fast {fast:.4f}"


@pytest.mark.parametrize("offset", [0.0, 0.3, 0.6])
def test_a_standing_robot_gets_at_least_the_berth_of_a_standing_person(world_cfg, offset):
    """A person walks down a corridor past an obstacle standing on the centre line (``offset``
    m to the side of the walker's line): a robot, then a person who wants to stay put (speed 0).
    The walker's smallest body-to-body gap to the robot is at least that to the person."""
    crowd, mid = corridor_crowd(world_cfg, width=3.0, length=14.0, num_humans=2, noise_std=0.0)
    far = torch.tensor([[100.0, 100.0]])

    def walker_and(obstacle_y: float) -> CrowdState:
        return CrowdState(
            pos=torch.tensor([[[1.5, mid + offset], [7.0, obstacle_y]]]),
            vel=torch.zeros(1, 2, 2),
            radius=torch.tensor([[0.25, 0.25]]),
            pref_speed=torch.tensor([[1.1, 0.0]]),  # the second one stands
            goal=torch.tensor([[1, 1]]),  # east
            slow_time=torch.zeros(1, 2),
            is_wheelchair=torch.zeros(1, 2, dtype=torch.bool),
        )

    g = torch.Generator().manual_seed(0)
    # The robot: the second human is moved out of the way, the robot stands where it stood.
    s = walker_and(100.0)
    robot = torch.tensor([[7.0, mid]])
    to_robot = float("inf")
    for _ in range(150):
        crowd.step(s, 0.1, robot, torch.zeros(1, 2), 0.25, g)  # a robot of a person's size
        to_robot = min(to_robot, float((s.pos[0, 0] - robot[0]).norm()) - 0.5)
    assert float(s.pos[0, 0, 0]) > 10.0, "the walker did not get past the robot"
    s = walker_and(mid)
    to_person = float("inf")
    for _ in range(150):
        crowd.step(s, 0.1, far, torch.zeros(1, 2), 0.25, g)
        to_person = min(to_person, float((s.pos[0, 0] - s.pos[0, 1]).norm()) - 0.5)
    assert to_robot >= to_person, f"gap to robot {to_robot:.3f} m < to person {to_person:.3f} m"


# --- who moved: the collision kinds ---------------------------------------------------------


def corridor_world(world_cfg, num_humans: int):
    """One env in a 2 m x 14 m corridor, its robot at rest at (5, centre) facing east."""
    occ = corridor_map(width=2.0, length=14.0)
    fields = build_goal_fields(occ, clearance=0.25, num_goals=2)
    world = build_world(
        dict(world_cfg["map"], route_min_length=5.0),
        dict(world_cfg["crowd"], num_humans=num_humans),
        world_cfg["robot"],
        world_cfg["lidar"],
        1,
        occ_map=occ,
        fields=fields,
    )
    mid = occ.size_m[1] / 2
    world.robot.pos[:] = torch.tensor([5.0, mid])
    world.robot.heading[:] = 0.0
    world.robot.v[:], world.robot.w[:] = 0.0, 0.0
    return world, mid


def place_person(world, x: float, y: float, pref_speed: float = 0.0) -> None:
    c = world.crowd
    c.pos[:] = torch.tensor([[[x, y]]])
    c.vel.zero_()
    c.pref_speed[:] = pref_speed
    c.radius[:] = 0.25


def kind(world) -> str:
    return COLLISION_KINDS[int(world.collision_kind[0])]


def test_driving_into_a_wall_is_the_robots(world_cfg):
    world, _ = corridor_world(world_cfg, 0)
    world.robot.heading[:] = torch.pi / 2  # facing the north wall, 0.8 m of free space
    for _ in range(20):
        world.step(torch.tensor([0.5]), torch.tensor([0.0]), 0.1)
    assert bool(world.collided[0]) and kind(world) == "wall"


def test_driving_into_a_standing_person_is_the_robots(world_cfg):
    world, mid = corridor_world(world_cfg, 1)
    place_person(world, 6.0, mid)  # 0.55 m of gap ahead; it wants to stay put
    for _ in range(20):
        world.step(torch.tensor([1.0]), torch.tensor([0.0]), 0.1)
        if bool(world.collided[0]):
            break
    assert bool(world.collided[0]) and kind(world) == "robot_into_person"


@pytest.mark.parametrize(("cmd_v", "expected"), [(0.0, "standing"), (0.5, "moving")])
def test_a_person_reaching_the_robot_is_the_persons(world_cfg, monkeypatch, cmd_v, expected):
    """The crowd's move puts a person on the robot (as a crowd without the guard would): the
    contact is booked to the person, as one into a standing or a moving robot."""
    world, mid = corridor_world(world_cfg, 1)
    place_person(world, 9.0, mid)
    world.robot.v[:] = cmd_v  # already at the commanded speed

    def walk_onto_robot(state, dt, robot_pos, robot_vel, robot_radius, generator):
        state.pos[:] = robot_pos[:, None] + torch.tensor([0.3, 0.0])  # 0.15 m of overlap
        return state

    monkeypatch.setattr(world.crowd_model, "step", walk_onto_robot)
    world.step(torch.tensor([cmd_v]), torch.tensor([0.0]), 0.1)
    assert bool(world.collided[0]) and kind(world) == f"person_into_{expected}_robot"
    first = kind(world)
    world.step(torch.tensor([0.0]), torch.tensor([0.0]), 0.1)
    assert kind(world) == first  # the first contact's kind stays until reset
    world.reset()
    assert kind(world) == "none" and not bool(world.collided[0])


def test_a_person_already_on_a_standing_robot_is_the_persons(world_cfg):
    """A person on the robot when the step begins (the robot does not move into it): the
    robot's motion check books it to the person."""
    world, mid = corridor_world(world_cfg, 1)
    place_person(world, 5.3, mid)
    world.step(torch.tensor([0.0]), torch.tensor([0.0]), 0.1)
    assert bool(world.collided[0]) and kind(world) == "person_into_standing_robot"
