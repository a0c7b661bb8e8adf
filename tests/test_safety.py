"""The collision monitor (ptdrl/envs/navstack/safety.py) against hand geometry: each expected zone
comes from distances worked out here with ``math``, not from the module's helpers."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import torch
import yaml

from ptdrl.config import bind
from ptdrl.envs.navstack.safety import (
    ZONE_FREE,
    ZONE_SLOW,
    ZONE_STOP,
    SafetyConfig,
    limit_speed,
)

CONF = Path(__file__).resolve().parents[1] / "conf" / "safety"
R = 0.2  # m, robot radius
MAX_RANGE = 3.5  # m
# stop disc 0.25 m over 0.5 s, slow-down disc 0.5 m over 1.5 s, poses every 0.1 s
ZONES = {
    "enabled": True,
    "stop_margin": 0.05,
    "slow_margin": 0.3,
    "stop_time": 0.5,
    "slow_time": 1.5,
    "slow_ratio": 0.4,
    "time_samples": 15,
    "ignore_static_map": True,
    "static_tolerance": 0.1,
}
CFG = bind(SafetyConfig, ZONES, "safety")
STOP_R = R + CFG.stop_margin  # 0.25 m
SLOW_R = R + CFG.slow_margin  # 0.5 m
TIMES = [0.1 * k for k in range(1, 16)]  # s, the sampled poses


def scan(points: list[tuple[float, float] | None], extra_angles: tuple[float, ...] = ()):
    """``ranges [B, N]`` and ``beam_angles [N]``: env b sees only ``points[b] = (angle, range)``
    (None: nothing); the beams are every 90 degrees plus the points' own angles."""
    angles = [0.0, math.pi / 2, math.pi, -math.pi / 2, *extra_angles]
    for p in points:
        if p is not None and p[0] not in angles:
            angles.append(p[0])
    ranges = torch.full((len(points), len(angles)), MAX_RANGE)
    for b, p in enumerate(points):
        if p is not None:
            ranges[b, angles.index(p[0])] = p[1]
    return ranges, torch.tensor(angles)


def run(cmd_v, cmd_w, points, cfg=CFG, max_range=MAX_RANGE):
    ranges, angles = scan(points)
    v, w, zone = limit_speed(
        cfg, torch.tensor(cmd_v), torch.tensor(cmd_w), ranges, angles, max_range, R
    )
    return v.tolist(), w.tolist(), zone.tolist()


def arc(v: float, w: float, t: float) -> tuple[float, float]:
    """Hand unicycle arc from the origin facing +x (w != 0)."""
    return v / w * math.sin(w * t), v / w * (1 - math.cos(w * t))


def test_point_ahead_slow_then_stop():
    # 0.6 m ahead at 0.5 m/s: after 0.5 s the robot is at x = 0.25, 0.35 m from the point, outside
    # the 0.25 m stop disc; by 1.5 s it reaches x = 0.75, passing within 0.5 m (from x = 0.1)
    assert 0.6 - 0.5 * 0.5 >= STOP_R and 0.6 - 0.5 * 1.5 < SLOW_R
    v, w, zone = run([0.5], [0.0], [(0.0, 0.6)])
    assert zone == [ZONE_SLOW]
    assert v == pytest.approx([0.4 * 0.5]) and w == [0.0]
    # at 1.0 m/s it is at x = 0.5 after 0.5 s: 0.1 m from the point, inside the stop disc
    assert abs(0.6 - 1.0 * 0.5) < STOP_R
    v, w, zone = run([1.0], [0.3], [(0.0, 0.6)])
    assert zone == [ZONE_STOP] and v == [0.0]
    assert w == pytest.approx([0.3])  # the turn is kept
    # the slow-down arc scales both velocities
    v, w, zone = run([0.5], [0.2], [(0.0, 0.9)])
    # at 0.5 m/s, 0.2 rad/s the arc after 1.5 s ends near (0.74, 0.11): ~0.2 m from (0.9, 0)
    x, y = arc(0.5, 0.2, 1.5)
    assert math.hypot(0.9 - x, y) < SLOW_R
    x5, y5 = arc(0.5, 0.2, 0.5)
    assert math.hypot(0.9 - x5, y5) >= STOP_R
    assert zone == [ZONE_SLOW]
    assert v == pytest.approx([0.2]) and w == pytest.approx([0.08])


def test_point_behind_while_driving_forward_is_free():
    # 0.22 m behind at 0.25 m/s: after 0.1 s the robot is at x = 0.025, 0.245 m from the point,
    # inside the 0.25 m stop disc but farther than from the origin (0.22 m): driving away
    assert 0.22 + 0.25 * 0.1 < STOP_R and 0.22 + 0.25 * 0.1 > 0.22
    v, w, zone = run([0.25], [0.0], [(math.pi, 0.22)])
    assert zone == [ZONE_FREE] and v == [0.25] and w == [0.0]


def test_point_beside_while_turning_in_place_is_free():
    # 0.25 m to the left, inside the stop disc and the slow-down disc, but v = 0: every pose is
    # the origin, no point gets any closer
    v, w, zone = run([0.0], [1.0], [(math.pi / 2, 0.25)])
    assert zone == [ZONE_FREE] and v == [0.0] and w == [1.0]
    # beside while driving straight: x² + 0.3² > 0.3² for every pose, the point only recedes
    v, w, zone = run([0.5], [0.0], [(-math.pi / 2, 0.3)])
    assert zone == [ZONE_FREE] and v == [0.5]


def test_point_on_curved_arc():
    # v = 0.6 m/s, w = 2 rad/s: a circle of radius 0.3 m about (0, 0.3). After 1.5 s (3 rad) the
    # robot is at (0.3 sin 3, 0.3 (1 - cos 3)) = (0.042, 0.597); put a point there
    px, py = 0.3 * math.sin(3.0), 0.3 * (1 - math.cos(3.0))
    angle, r = math.atan2(py, px), math.hypot(px, py)
    # the stop poses (t <= 0.5 s, up to 1 rad) stay > 0.25 m away: the nearest, at 0.5 s, is
    # (0.252, 0.138), 0.505 m from the point
    sx, sy = 0.3 * math.sin(1.0), 0.3 * (1 - math.cos(1.0))
    nearest = min(math.hypot(px - x, py - y) for x, y in (arc(0.6, 2.0, t) for t in TIMES[:5]))
    assert nearest > STOP_R
    assert math.hypot(px - sx, py - sy) == pytest.approx(0.505, abs=1e-3)
    v, w, zone = run([0.6], [2.0], [(angle, r)])
    assert zone == [ZONE_SLOW]
    assert v == pytest.approx([0.24]) and w == pytest.approx([0.8])
    # straight at 0.6 m/s the robot passes at the point's y = 0.597 > 0.5 m: free
    assert py > SLOW_R
    _, _, zone = run([0.6], [0.0], [(angle, r)])
    assert zone == [ZONE_FREE]
    # turning the other way it drives away from the point: free
    _, _, zone = run([0.6], [-2.0], [(angle, r)])
    assert zone == [ZONE_FREE]
    # a point on the arc at 0.5 s is inside the stop disc of the 0.5 s pose
    v, w, zone = run([0.6], [2.0], [(math.atan2(sy, sx), math.hypot(sx, sy))])
    assert zone == [ZONE_STOP] and v == [0.0] and w == [2.0]


def test_just_inside_and_outside_the_stop_distance_on_an_arc():
    # v = 0.6 m/s, w = 2 rad/s: after 0.5 s the robot is at (0.3 sin 1, 0.3 (1 - cos 1)) heading
    # 1 rad; points 0.25 m -+ 1 mm ahead of it along that heading
    sx, sy = 0.3 * math.sin(1.0), 0.3 * (1 - math.cos(1.0))
    points = []
    for d in (STOP_R - 1e-3, STOP_R + 1e-3):
        px, py = sx + d * math.cos(1.0), sy + d * math.sin(1.0)
        # the earlier stop poses are farther from it: the 0.5 s pose decides
        nearest = min(math.hypot(px - x, py - y) for x, y in (arc(0.6, 2.0, t) for t in TIMES[:5]))
        assert nearest == pytest.approx(d)
        points.append((math.atan2(py, px), math.hypot(px, py)))
    v, w, zone = run([0.6, 0.6], [2.0, 2.0], points)
    assert zone == [ZONE_STOP, ZONE_SLOW]
    assert v == pytest.approx([0.0, 0.24]) and w == pytest.approx([2.0, 0.8])


def test_just_inside_and_outside_the_stop_distance():
    # straight at 0.5 m/s the last stop pose (0.5 s) is at x = 0.25; the stop disc reaches
    # x = 0.25 + 0.25 = 0.5
    edge = 0.5 * CFG.stop_time + STOP_R
    assert edge == pytest.approx(0.5)
    v, _, zone = run([0.5, 0.5], [0.0, 0.0], [(0.0, edge - 1e-3), (0.0, edge + 1e-3)])
    assert zone == [ZONE_STOP, ZONE_SLOW]
    assert v == pytest.approx([0.0, 0.2])
    # the slow-down disc at the last pose (1.5 s, x = 0.75) reaches 1.25 m
    edge = 0.5 * CFG.slow_time + SLOW_R
    _, _, zone = run([0.5, 0.5], [0.0, 0.0], [(0.0, edge - 1e-3), (0.0, edge + 1e-3)])
    assert zone == [ZONE_SLOW, ZONE_FREE]


def test_max_range_rays_are_ignored():
    # with max_range 0.6 a ray at 0.6 m is no return; 0.59 m would stop 1 m/s (0.09 m from the
    # 0.5 s pose at x = 0.5)
    v, w, zone = run([1.0, 1.0], [0.0, 0.0], [(0.0, 0.6), (0.0, 0.59)], max_range=0.6)
    assert zone == [ZONE_FREE, ZONE_STOP] and v == [1.0, 0.0]
    # inf / NaN rays are no return either, and leave no NaN
    ranges = torch.tensor([[math.inf, math.nan, MAX_RANGE, 5.0]])
    angles = torch.tensor([0.0, 0.1, -0.1, 0.2])
    v, w, zone = limit_speed(CFG, torch.tensor([1.0]), torch.tensor([0.0]), ranges, angles, 3.5, R)
    assert zone.tolist() == [ZONE_FREE] and v.tolist() == [1.0] and w.tolist() == [0.0]


def test_batch_gives_each_env_its_own_zone():
    px, py = 0.3 * math.sin(3.0), 0.3 * (1 - math.cos(3.0))  # on the 0.6 m/s, 2 rad/s arc
    # env 1: 1 m/s, 0.5 rad/s is at (2 sin 0.25, 2 (1 - cos 0.25)) = (0.495, 0.062) after 0.5 s,
    # 0.12 m from the point 0.6 m ahead
    x, y = arc(1.0, 0.5, 0.5)
    assert math.hypot(0.6 - x, y) < STOP_R
    cmd_v = [0.5, 1.0, 0.25, 0.0, 0.6, 1.0]
    cmd_w = [0.0, 0.5, 0.0, 1.0, 2.0, 0.0]
    points = [
        (0.0, 0.6),  # ahead, slow (first test)
        (0.0, 0.6),  # ahead at 1 m/s, stop
        (math.pi, 0.22),  # behind, free
        (math.pi / 2, 0.25),  # beside, turning in place, free
        (math.atan2(py, px), math.hypot(px, py)),  # on the arc, slow
        None,  # nothing seen, free
    ]
    v, w, zone = run(cmd_v, cmd_w, points)
    assert zone == [ZONE_SLOW, ZONE_STOP, ZONE_FREE, ZONE_FREE, ZONE_SLOW, ZONE_FREE]
    assert v == pytest.approx([0.2, 0.0, 0.25, 0.0, 0.24, 1.0])
    assert w == pytest.approx([0.0, 0.5, 0.0, 1.0, 0.8, 0.0])


def test_w_zero_and_tiny_give_no_nan():
    cmd_w = [0.0, -0.0, 1e-30, 1e-8, -1e-8]
    ranges, angles = scan([(0.0, 0.6)] * len(cmd_w))
    v, w, zone = limit_speed(
        CFG, torch.full((len(cmd_w),), 0.5), torch.tensor(cmd_w), ranges, angles, MAX_RANGE, R
    )
    assert torch.isfinite(v).all() and torch.isfinite(w).all()
    assert zone.tolist() == [ZONE_SLOW] * len(cmd_w)  # as the straight case
    assert v.dtype == torch.float32 and zone.dtype == torch.int8


def test_ignored_points_do_not_count():
    """The point 0.3 m ahead stops the robot (see above) unless it is passed as ignored; a point
    that is not ignored still counts beside an ignored one."""
    ranges, angles = scan([(0.0, 0.3), (0.0, 0.3)], extra_angles=(0.1,))
    ranges[1, 4] = 0.3  # env 1 also sees a point on the beam at 0.1 rad
    ignored = torch.zeros_like(ranges, dtype=torch.bool)
    ignored[:, 0] = True
    cmd = torch.tensor([1.0, 1.0])
    v, _, zone = limit_speed(CFG, cmd, torch.zeros(2), ranges, angles, MAX_RANGE, R, ignored)
    assert zone.tolist() == [ZONE_FREE, ZONE_STOP] and v.tolist() == [1.0, 0.0]


def test_disabled_returns_inputs_unchanged():
    cfg = dataclasses.replace(CFG, enabled=False)
    ranges, angles = scan([(0.0, 0.3), (0.0, 0.3)])
    cmd_v, cmd_w = torch.tensor([1.0, 0.5]), torch.tensor([0.2, -0.3])
    v, w, zone = limit_speed(cfg, cmd_v, cmd_w, ranges, angles, MAX_RANGE, R)
    assert torch.equal(v, cmd_v) and torch.equal(w, cmd_w)
    assert zone.tolist() == [ZONE_FREE, ZONE_FREE] and zone.dtype == torch.int8


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("stop_margin", -0.01),
        ("slow_margin", -0.01),
        ("slow_margin", 0.01),  # < stop_margin 0.05
        ("stop_time", 0.0),
        ("stop_time", -1.0),
        ("slow_time", 0.0),
        ("slow_time", 0.4),  # < stop_time 0.5
        ("slow_ratio", 0.0),
        ("slow_ratio", 1.5),
        ("time_samples", 0),
        ("time_samples", 2),  # 0.75 s apart: none within stop_time 0.5 s
        ("time_samples", 2.5),
        ("enabled", "yes"),
        ("ignore_static_map", "yes"),
        ("static_tolerance", -0.1),
        ("static_tolerance", math.nan),
        *[(f, math.nan) for f in ("stop_margin", "slow_margin", "stop_time", "slow_time")],
        ("slow_ratio", math.nan),
        ("time_samples", math.nan),
    ],
)
def test_bad_config_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"safety\.{field}\b.*{value!r}"):
        dataclasses.replace(CFG, **{field: value})


def test_yaml_group():
    on = SafetyConfig(**yaml.safe_load((CONF / "enabled.yaml").read_text()))
    off = SafetyConfig(**yaml.safe_load((CONF / "disabled.yaml").read_text()))
    assert on.enabled and off == dataclasses.replace(on, enabled=False)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    points = [(0.0, 0.6), (0.0, 0.6), (math.pi, 0.22), None]
    ranges, angles = scan(points)
    cmd_v, cmd_w = torch.tensor([0.5, 1.0, 0.25, 0.3]), torch.tensor([0.0, 0.5, 0.0, 0.0])
    cpu = limit_speed(CFG, cmd_v, cmd_w, ranges, angles, MAX_RANGE, R)
    gpu = limit_speed(CFG, cmd_v.cuda(), cmd_w.cuda(), ranges.cuda(), angles.cuda(), MAX_RANGE, R)
    assert all(g.is_cuda for g in gpu)
    for c, g in zip(cpu, gpu, strict=True):
        torch.testing.assert_close(g.cpu(), c)
