"""The batched world: determinism, partial resets, the shared ROS maps, config errors."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import SHARED_MAPS

from ptdrl.envs.world.build import build_world, load_map
from ptdrl.envs.world.crowd import CrowdState


def make(world_cfg, hospital, batch=4, seed=0, compile=False, **crowd):
    m, f = hospital
    return build_world(
        world_cfg["map"],
        dict(world_cfg["crowd"], **crowd),
        world_cfg["robot"],
        dict(world_cfg["lidar"], noise_std=0.01),
        batch,
        seed,
        occ_map=m,
        fields=f,
        compile=compile,
    )


def snapshot(world) -> list[torch.Tensor]:
    crowd = [getattr(world.crowd, f.name) for f in dataclasses.fields(CrowdState)]
    r = world.robot
    return [r.pos, r.heading, r.v, r.w, world.goal, world.collided, world.ranges, *crowd]


def drive(world, steps=30):
    b = world.batch_size
    for k in range(steps):
        world.step(torch.full((b,), 0.5), torch.full((b,), 0.3 * (-1) ** (k // 10)), 0.1)


def test_same_seed_same_world_bit_for_bit(world_cfg, hospital):
    a, b = make(world_cfg, hospital, seed=7), make(world_cfg, hospital, seed=7)
    drive(a), drive(b)
    for x, y in zip(snapshot(a), snapshot(b), strict=True):
        assert torch.equal(x, y)
    c = make(world_cfg, hospital, seed=8)
    drive(c)
    assert not torch.equal(a.robot.pos, c.robot.pos)
    # Re-seeding reproduces a run too.
    a.seed(3), a.reset()
    drive(a)
    b.seed(3), b.reset()
    drive(b)
    assert all(torch.equal(x, y) for x, y in zip(snapshot(a), snapshot(b), strict=True))


def test_compiled_motion_matches_eager(world_cfg, hospital):
    """``compile=True`` (torch.compile of the robot's and the crowd's motion) follows the eager
    world to float rounding: same seed, same commands, 40 steps among 12 humans."""
    eager = make(world_cfg, hospital, batch=3, seed=5, num_humans=12)
    compiled = make(world_cfg, hospital, batch=3, seed=5, num_humans=12, compile=True)
    start = [x.clone() for x in snapshot(eager)]
    drive(eager, 40), drive(compiled, 40)
    a, b = snapshot(eager), snapshot(compiled)
    assert (a[0] - start[0]).norm(dim=-1).min() > 0.5  # the robots drove
    assert (a[7] - start[7]).norm(dim=-1).mean() > 1.0  # the humans walked
    for x, y in zip(a, b, strict=True):
        if x.dtype.is_floating_point:
            torch.testing.assert_close(y, x, atol=1e-3, rtol=0)
        else:
            assert torch.equal(x, y)


def test_partial_reset_leaves_other_envs_untouched(world_cfg, hospital):
    w = make(world_cfg, hospital, batch=6)
    drive(w, 10)
    before = [x.clone() for x in snapshot(w)]
    mask = torch.tensor([True, False, False, True, False, False])
    w.reset(mask)
    after = snapshot(w)
    for x, y in zip(before, after, strict=True):
        assert torch.equal(x[~mask], y[~mask])
    assert not torch.equal(before[0][mask], after[0][mask])
    assert torch.all(w.robot.v[mask] == 0) and torch.all(w.crowd.vel[mask] == 0)
    assert torch.all(w.distance_to_goal()[mask] >= world_cfg["map"]["route_min_length"])


def test_zero_humans_and_many_humans(world_cfg, hospital):
    w0 = make(world_cfg, hospital, num_humans=0)
    drive(w0, 5)
    assert w0.crowd.pos.shape == (4, 0, 2)
    assert torch.isinf(w0.nearest_human_distance()).all()
    w64 = make(world_cfg, hospital, batch=2, num_humans=64)
    drive(w64, 5)
    assert w64.crowd.pos.shape == (2, 64, 2)


@pytest.mark.parametrize(
    "name, size_m, origin",
    [
        ("aws_hospital", (80.0, 80.0), (-40.0, -40.0)),
        ("aws_small_house", (25.0, 25.0), (-12.5, -12.5)),
    ],
)
def test_shared_ros_maps_load_and_run(world_cfg, name, size_m, origin):
    path = SHARED_MAPS / name / "map.yaml"
    if not path.exists():
        pytest.skip(f"shared maps not found at {path}")
    from conftest import compose_config

    cfg = compose_config("world", [f"map={name}", f"map.path={path}"])
    m = load_map(cfg["map"])
    assert m.size_m == pytest.approx(size_m) and m.origin == pytest.approx(origin)
    w = build_world(
        cfg["map"], dict(cfg["crowd"], num_humans=8), cfg["robot"], cfg["lidar"], 3, occ_map=m
    )
    drive(w, 10)
    assert not bool(m.is_occupied(w.robot.pos).any())
    assert (w.ranges < cfg["lidar"]["max_range"]).any()


def test_bad_config_keys_are_named(world_cfg, hospital):
    with pytest.raises(ValueError, match=r"config 'crowd': unknown keys \['num_humanz'\]"):
        make(world_cfg, hospital, num_humanz=3)
    with pytest.raises(ValueError, match="num_humans must be >= 0"):
        make(world_cfg, hospital, num_humans=-1)
    from ptdrl.envs.world.maps import MapError

    with pytest.raises(MapError, match="field 'kind'"):
        load_map(dict(world_cfg["map"], kind="gazebo"))
