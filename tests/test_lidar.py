"""Lidar ray casts against an exact brute-force reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ptdrl.envs.world.lidar import LidarConfig, raycast_disks, raycast_static, scan
from ptdrl.envs.world.maps import OccupancyMap


def reference_static(
    occ: np.ndarray, res: float, origin, org: np.ndarray, dirs: np.ndarray, max_range: float
):
    """Exact entry distance into the union of occupied squares (slab test against every
    occupied cell, and the map border as occupied), brute force in numpy."""
    h, w = occ.shape
    border = np.zeros((h + 2, w + 2), bool)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    border[1:-1, 1:-1] = occ
    rows, cols = np.nonzero(border)
    x0 = origin[0] + (cols - 1) * res
    y0 = origin[1] + (rows - 1) * res
    out = np.full(len(org), max_range)
    for k in range(len(org)):
        ox, oy = org[k]
        dx, dy = dirs[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx1, tx2 = (x0 - ox) / dx, (x0 + res - ox) / dx
            ty1, ty2 = (y0 - oy) / dy, (y0 + res - oy) / dy
        # A ray parallel to a slab is inside it for all t, or never.
        tx1 = np.where(dx == 0, np.where((ox >= x0) & (ox < x0 + res), -np.inf, np.inf), tx1)
        tx2 = np.where(dx == 0, np.inf, tx2)
        ty1 = np.where(dy == 0, np.where((oy >= y0) & (oy < y0 + res), -np.inf, np.inf), ty1)
        ty2 = np.where(dy == 0, np.inf, ty2)
        t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
        t_out = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
        ok = (t_out >= np.maximum(t_in, 0)) & (t_out > 0)
        if ok.any():
            out[k] = min(max_range, max(0.0, t_in[ok].min()))
    return out


def random_scene(seed: int, size: int = 80, res: float = 0.05):
    rng = np.random.default_rng(seed)
    occ = rng.random((size, size)) < 0.03
    for _ in range(4):  # a few straight and one-cell walls
        r, c = rng.integers(5, size - 5, 2)
        if rng.random() < 0.5:
            occ[r, c : c + rng.integers(5, 40)] = True
        else:
            occ[r : r + rng.integers(5, 40), c] = True
    m = OccupancyMap.from_occupancy(occ, res, (-1.0, 2.0))
    return rng, occ, m


@pytest.mark.parametrize("compiled", [False, True])
def test_static_ranges_match_exact_reference_on_random_scenes(compiled):
    # compiled: the fixed-shape first phase under torch.compile (env.compile=true)
    for seed in range(3):
        rng, occ, m = random_scene(seed)
        free = np.argwhere(~occ)
        pick = free[rng.integers(len(free), size=60)]
        org = np.stack(
            [
                m.origin[0] + (pick[:, 1] + rng.random(60)) * m.resolution,
                m.origin[1] + (pick[:, 0] + rng.random(60)) * m.resolution,
            ],
            1,
        )
        org = np.repeat(org, 12, 0)
        ang = rng.uniform(0, 2 * np.pi, len(org))
        ang[::7] = np.pi / 2 * rng.integers(0, 4, len(ang[::7]))  # axis-aligned rays too
        dirs = np.stack([np.cos(ang), np.sin(ang)], 1)
        got = raycast_static(
            m,
            torch.tensor(org, dtype=torch.float32),
            torch.tensor(dirs, dtype=torch.float32),
            3.5,
            compiled=compiled,
        ).numpy()
        ref = reference_static(occ, m.resolution, m.origin, org, dirs, 3.5)
        err = np.abs(got - ref)
        assert err.max() < m.resolution / 2, f"seed {seed}: max error {err.max():.4f} m"
        assert np.mean(err < 1e-3) > 0.99  # essentially exact


def test_one_cell_wall_is_never_crossed():
    res = 0.05
    occ = np.zeros((100, 100), bool)
    occ[:, 50] = True  # vertical one-cell wall at x in [2.5, 2.55)
    stair = np.zeros((100, 100), bool)
    idx = np.arange(100)
    stair[idx, idx] = True  # 4-connected diagonal staircase
    stair[idx[1:], idx[:-1]] = True
    for grid, side in ((occ, "vertical"), (stair, "diagonal")):
        m = OccupancyMap.from_occupancy(grid, res, (0.0, 0.0))
        rng = np.random.default_rng(1)
        n = 4000
        if side == "vertical":
            org = np.stack([rng.uniform(0.3, 2.45, n), rng.uniform(0.3, 4.7, n)], 1)
        else:  # below the staircase (x > y)
            x = rng.uniform(0.5, 4.7, n)
            org = np.stack([x, x - rng.uniform(0.2, 0.4, n)], 1)
        ang = rng.uniform(0, 2 * np.pi, n)
        dirs = np.stack([np.cos(ang), np.sin(ang)], 1)
        r = raycast_static(
            m, torch.tensor(org, dtype=torch.float32), torch.tensor(dirs, dtype=torch.float32), 10.0
        ).numpy()
        end = org + r[:, None] * dirs * 0.999
        if side == "vertical":
            assert (end[:, 0] <= 2.5 + 1e-4).all()
        else:
            assert (end[:, 0] >= end[:, 1] - 1e-3).all()


def test_disk_ranges_match_analytic_reference():
    rng = np.random.default_rng(0)
    b, n, h = 4, 90, 6
    origins = torch.tensor(rng.uniform(-1, 1, (b, 2)), dtype=torch.float32)
    centres = torch.tensor(rng.uniform(-3, 3, (b, h, 2)), dtype=torch.float32)
    radii = torch.tensor(rng.uniform(0.2, 0.4, (b, h)), dtype=torch.float32)
    angles = torch.tensor(rng.uniform(0, 2 * np.pi, (b, n)), dtype=torch.float32)
    got = raycast_disks(origins, angles, centres, radii, 3.5).numpy()
    # Reference: sample each ray finely and find the first point inside any disk.
    t = np.arange(0, 3.5, 5e-4)
    for i in range(b):
        for j in range(n):
            d = np.array([math.cos(angles[i, j]), math.sin(angles[i, j])])
            pts = origins[i].numpy() + t[:, None] * d
            inside = (
                np.linalg.norm(pts[:, None] - centres[i].numpy()[None], axis=-1) <= radii[i].numpy()
            ).any(1)
            ref = t[np.argmax(inside)] if inside.any() else 3.5
            assert abs(got[i, j] - ref) < 1e-3


def test_scan_combines_map_and_humans_and_is_relative_to_heading():
    occ = np.zeros((100, 100), bool)
    occ[:, 80] = True  # wall at x = 4.0
    m = OccupancyMap.from_occupancy(occ, 0.05, (0.0, 0.0))
    cfg = LidarConfig(num_beams=4, max_range=3.5, angle_min=0.0, noise_std=0.0)
    pos = torch.tensor([[2.0, 2.5], [2.0, 2.5]])
    heading = torch.tensor([0.0, math.pi / 2])
    humans = torch.tensor([[[2.0, 4.0]], [[9.0, 9.0]]])  # env 0: a human 1.5 m up (+y)
    r = scan(cfg, m, pos, heading, humans, torch.tensor([[0.25], [0.25]]))
    # env 0, heading 0: beam 0 (+x) wall at 2.0 m; beam 1 (+y) human at 1.25 m.
    assert torch.allclose(r[0, 0], torch.tensor(2.0), atol=1e-4)
    assert torch.allclose(r[0, 1], torch.tensor(1.25), atol=1e-4)
    # env 1, heading +y: beam 3 (-90 deg from heading) points at +x: the wall at 2.0 m.
    assert torch.allclose(r[1, 3], torch.tensor(2.0), atol=1e-4)
    assert torch.allclose(r[1, 0], torch.tensor(2.5), atol=1e-4)  # the map's edge counts as a wall
    assert r[0, 2] == 2.0 or torch.allclose(r[0, 2], torch.tensor(2.0), atol=1e-4)  # -x: the edge


def test_noise_is_added_to_hits_only():
    occ = np.zeros((100, 200), bool)
    occ[:, 180] = True  # wall at x = 4.0; the map spans x in [-5, 5)
    m = OccupancyMap.from_occupancy(occ, 0.05, (-5.0, 0.0))
    cfg = LidarConfig(num_beams=360, max_range=3.5, angle_min=0.0, noise_std=0.02)
    g = torch.Generator().manual_seed(0)
    pos = torch.tensor([[2.0, 2.5]]).repeat(200, 1)
    r = scan(cfg, m, pos, torch.zeros(200), torch.zeros(200, 0, 2), torch.zeros(200, 0), g)
    assert abs(float(r[:, 0].std()) - 0.02) < 0.004
    assert abs(float(r[:, 0].mean()) - 2.0) < 0.005
    assert (r[:, 180] == 3.5).all()  # -x: nothing within range
