"""Ground-truth context labels: the documented rule on hand-made situations."""

from __future__ import annotations

import math

import torch
from conftest import corridor_map

from ptdrl.config import bind
from ptdrl.envs.contexts import CONTEXTS, ContextConfig, context_labels, corridor_width, path_turn
from ptdrl.envs.world.lidar import LidarConfig, scan

# The thresholds these hand-made situations are drawn for (conf/env/ may change its own).
CONTEXT_THRESHOLDS = {
    "human_distance": 1.5,
    "corridor_width": 2.5,
    "curve_angle_deg": 45.0,
    "curve_lookahead": 2.0,
    "curve_chord": 0.5,
}
CFG = bind(ContextConfig, CONTEXT_THRESHOLDS, "env.contexts")


def test_corridor_width_is_wall_to_wall():
    m = corridor_map(width=2.0, length=10.0)  # 40 free rows of 0.05 m between the walls
    width = corridor_width(
        m, torch.tensor([[5.0, 1.1], [5.0, 0.6]]), torch.tensor([0.0, math.pi]), 6.0
    )
    assert torch.allclose(width, torch.tensor([2.0, 2.0]), atol=1e-4)


def test_rays_capped_at_the_threshold_give_the_same_corridor_labels(world_cfg):
    # ground_truth_contexts casts the side rays only up to corridor_width: compare with long rays
    # at random free poses of the procedural hospital.
    from ptdrl.envs.world.build import load_map

    m = load_map(world_cfg["map"])
    gen = torch.Generator().manual_seed(0)
    free = (~m.occupied).nonzero()
    rc = free[torch.randint(0, free.shape[0], (4000,), generator=gen)]
    pos = m.cell_center(rc)
    heading = torch.rand(4000, generator=gen) * 2 * math.pi
    long_rays = corridor_width(m, pos, heading, 20.0)
    capped = corridor_width(m, pos, heading, CFG.corridor_width)
    assert 0.1 < float((long_rays < CFG.corridor_width).float().mean()) < 0.9  # both kinds occur
    assert torch.equal(long_rays < CFG.corridor_width, capped < CFG.corridor_width)
    # The env takes the two side distances from the lidar's batch of rays (``World.
    # side_clearance``: 3.5 m range, sphere tracing): same width and labels.
    lidar = LidarConfig(**world_cfg["lidar"])
    empty = torch.zeros(4000, 0)
    _, sides = scan(lidar, m, pos, heading, empty[..., None].expand(-1, -1, 2), empty, None, True)
    assert sides.shape == (4000, 2)
    near = long_rays < 3.0  # both sides within the lidar's range
    torch.testing.assert_close(sides.sum(1)[near], long_rays[near], atol=1e-4, rtol=0)
    assert torch.equal(sides.sum(1) < CFG.corridor_width, long_rays < CFG.corridor_width)


def test_path_turn_sees_a_corner_within_the_lookahead():
    xs = torch.arange(0, 3.0, 0.1)
    straight = torch.stack([xs, torch.zeros_like(xs)], -1)
    corner = torch.cat(
        [straight[:15], torch.stack([torch.full((15,), 1.4), torch.arange(1, 16) * 0.1], -1)]
    )
    pts = torch.stack([straight, corner])
    lengths = torch.tensor([30, 30])
    turn = path_turn(pts, lengths, torch.tensor([0, 0]), lookahead=2.0, chord=0.5)
    assert float(turn[0]) < 1e-4
    assert abs(float(turn[1]) - math.pi / 2) < 0.05
    far = path_turn(pts, lengths, torch.tensor([0, 0]), lookahead=0.5, chord=0.5)
    assert float(far[1]) < math.radians(45)  # the corner is 1.4 m ahead: beyond a 0.5 m lookahead


def test_labels_follow_the_priority_of_the_rule():
    gap = torch.tensor([3.0, 3.0, 3.0, 1.0, 1.0, 2.0])
    width = torch.tensor([5.0, 2.0, 2.0, 2.0, 5.0, 5.0])
    turn = torch.tensor([0.0, 0.0, 1.0, 1.0, 0.0, 0.5])
    got = [CONTEXTS[i] for i in context_labels(CFG, gap, width, turn).tolist()]
    assert got == ["open", "corridor", "curve", "obstacles", "obstacles", "open"]
