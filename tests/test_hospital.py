"""Procedural hospital: determinism, envelope, connectivity, doors, corridors, places, furniture.

The checks measure the grid independently of the generator's own checks: reachability uses a
disk dilation + ``scipy.sparse.csgraph`` (the generator uses a distance transform + label), doors
are measured by scanning the wall ring around each room, corridor widths by scanning lines.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import torch
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from ptdrl.envs.world.hospital import (
    HospitalLayout,
    generate_hospital,
    generate_hospital_layout,
    make_params,
)
from ptdrl.envs.world.maps import OccupancyMap

SEEDS = list(range(10))
RES = 0.05


@functools.cache
def layout(seed: int) -> HospitalLayout:
    return generate_hospital_layout(seed)


def to_cell(lay: HospitalLayout, x: float, y: float) -> tuple[int, int]:
    return (
        math.floor((y - lay.origin[1]) / lay.resolution),
        math.floor((x - lay.origin[0]) / lay.resolution),
    )


def rect_cells(lay: HospitalLayout, rect: tuple[float, float, float, float]) -> tuple[int, ...]:
    x0, y0, x1, y1 = rect
    ox, oy = lay.origin
    res = lay.resolution
    return (
        round((y0 - oy) / res),
        round((y1 - oy) / res),
        round((x0 - ox) / res),
        round((x1 - ox) / res),
    )


def free_run(lay: HospitalLayout, start, end) -> tuple[float, bool]:
    """Length (m) of the free run through the midpoint of a scan line; touches an end?"""
    occ = lay.occupied
    p0, p1 = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(p1 - p0))
    step = lay.resolution / 8
    s = np.arange(0.0, length + 1e-9, step)
    pts = p0 + (p1 - p0)[None, :] * (s / length)[:, None]
    cols = np.floor((pts[:, 0] - lay.origin[0]) / lay.resolution).astype(int)
    rows = np.floor((pts[:, 1] - lay.origin[1]) / lay.resolution).astype(int)
    inside = (rows >= 0) & (rows < occ.shape[0]) & (cols >= 0) & (cols < occ.shape[1])
    free = inside & ~occ[rows.clip(0, occ.shape[0] - 1), cols.clip(0, occ.shape[1] - 1)]
    mid = len(s) // 2
    assert free[mid], "scan line midpoint is not free"
    lo = mid
    while lo > 0 and free[lo - 1]:
        lo -= 1
    hi = mid
    while hi < len(s) - 1 and free[hi + 1]:
        hi += 1
    return (hi - lo + 1) * step, lo == 0 or hi == len(s) - 1


# --- determinism and envelope ----------------------------------------------------------------


def test_same_seed_is_bit_identical() -> None:
    a, b = generate_hospital(3), generate_hospital(3)
    assert isinstance(a, OccupancyMap)
    assert torch.equal(a.occupied, b.occupied)
    assert a.places == b.places
    assert torch.equal(a.signed_distance, b.signed_distance)
    la, lb = generate_hospital_layout(3), generate_hospital_layout(3)
    assert la.rooms == lb.rooms and la.furniture == lb.furniture
    assert la.corridor_sections == lb.corridor_sections


def test_different_seeds_differ() -> None:
    grids = [layout(s).occupied for s in SEEDS[:5]]
    for i in range(len(grids)):
        for j in range(i + 1, len(grids)):
            assert grids[i].shape != grids[j].shape or (grids[i] != grids[j]).any()
    assert len({tuple(sorted(layout(s).places)) for s in SEEDS}) > 1


@pytest.mark.parametrize("seed", SEEDS)
def test_envelope_and_outer_wall(seed: int) -> None:
    lay = layout(seed)
    m = lay.to_map()
    assert m.origin == (0.0, 0.0)
    assert m.shape == (1000, 500)
    assert m.size_m == pytest.approx((25.0, 50.0))
    occ = lay.occupied
    assert occ[0].all() and occ[-1].all() and occ[:, 0].all() and occ[:, -1].all()
    # a closed outer wall at least 3 cells thick all round
    assert occ[:3].all() and occ[-3:].all() and occ[:, :3].all() and occ[:, -3:].all()
    assert 0.5 < (~occ).mean() < 0.95


def test_margin_and_size_knobs() -> None:
    m = generate_hospital(1, margin_m=0.5)
    assert m.origin == pytest.approx((-0.5, -0.5))
    assert m.size_m == pytest.approx((26.0, 51.0))
    base = generate_hospital(1)
    assert torch.equal(m.occupied[10:-10, 10:-10], base.occupied)
    assert m.places == base.places
    small = generate_hospital(2, width_m=22.0, length_m=40.0, resolution=0.1)
    assert small.size_m == pytest.approx((22.0, 40.0))


def test_hydra_style_ranges() -> None:
    lay = generate_hospital_layout(5, make_params(corridor_width=[2.0, 2.2], door_width=[1.0, 1.0]))
    for room in lay.rooms:
        if room.kind != "day_room":
            assert room.door.width == pytest.approx(1.0)
    for sec in lay.corridor_sections:
        assert 2.0 - 1e-6 <= sec.width <= 2.2 + 1e-6
    with pytest.raises(TypeError):
        make_params(no_such_knob=1)
    with pytest.raises(ValueError):
        generate_hospital(0, width_m=15.0)


# --- connectivity and places -----------------------------------------------------------------


def reachable_components(occ: np.ndarray, radius_cells: float) -> np.ndarray:
    """Component id per cell of the free space eroded by a disk (4-connected), -1 if blocked."""
    k = math.ceil(radius_cells)
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    disk = yy**2 + xx**2 <= radius_cells**2
    blocked = ndimage.binary_dilation(np.pad(occ, k, constant_values=True), structure=disk)
    ok = ~blocked[k:-k, k:-k]
    h, w = ok.shape
    idx = np.arange(h * w).reshape(h, w)
    right = ok[:, :-1] & ok[:, 1:]
    up = ok[:-1, :] & ok[1:, :]
    src = np.concatenate([idx[:, :-1][right], idx[:-1, :][up]])
    dst = np.concatenate([idx[:, 1:][right], idx[1:, :][up]])
    graph = sparse.coo_matrix((np.ones(src.size), (src, dst)), shape=(h * w, h * w))
    _, labels = csgraph.connected_components(graph, directed=False)
    labels = labels.reshape(h, w)
    return np.where(ok, labels, -1)


@pytest.mark.parametrize("seed", SEEDS)
def test_all_places_mutually_reachable_for_robot(seed: int) -> None:
    lay = layout(seed)
    robot = 0.2
    labels = reachable_components(lay.occupied, robot / lay.resolution + 0.5)
    ids = {name: labels[to_cell(lay, *xy)] for name, xy in lay.places.items()}
    assert all(v >= 0 for v in ids.values()), [n for n, v in ids.items() if v < 0]
    assert len(set(ids.values())) == 1, ids


@pytest.mark.parametrize("seed", SEEDS)
def test_places_clear_of_walls(seed: int) -> None:
    lay = layout(seed)
    edt = ndimage.distance_transform_edt(~lay.occupied) * lay.resolution
    for name, (x, y) in lay.places.items():
        i, j = to_cell(lay, x, y)
        assert not lay.occupied[i, j], name
        assert edt[i, j] - lay.resolution / 2 >= 0.5 - 1e-9, (name, edt[i, j])
    m = lay.to_map()
    pts = torch.tensor(list(m.places.values()), dtype=torch.float32)
    dist, _ = m.distance(pts)
    assert (dist >= 0.5 - 0.5 * lay.resolution).all()


@pytest.mark.parametrize("seed", SEEDS)
def test_places_and_rooms_inventory(seed: int) -> None:
    lay = layout(seed)
    names = set(lay.places)
    assert {"lobby", "nurses_station"} <= names
    assert sum(n.startswith("corridor_") for n in names) >= 4
    assert {r.name for r in lay.rooms} <= names
    patient = [r for r in lay.rooms if r.kind == "patient"]
    assert len(patient) >= 12
    wards: dict[str, int] = {}
    for r in patient:
        assert r.name.startswith(f"{r.ward}_room_")
        wards[r.ward] = wards.get(r.ward, 0) + 1
    assert len(wards) >= 3 and sum(v >= 2 for v in wards.values()) >= 3
    assert lay.info["curved_corners"], "at least one rounded corridor corner"
    x0, y0, x1, y1 = lay.areas["lobby"]
    assert x1 - x0 >= 8.0 and y1 - y0 >= 8.0
    for r in lay.rooms:
        if r.kind in ("patient", "office") and r.rect is not None:
            w, h = r.rect[2] - r.rect[0], r.rect[3] - r.rect[1]
            assert min(w, h) >= 3.0 - 1e-6, (r.name, w, h)


# --- doors, corridors, furniture --------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_each_room_has_one_door_of_door_width(seed: int) -> None:
    """Scan the ring of cells in the middle of each rectangular room's walls: one opening."""
    lay = layout(seed)
    occ = lay.occupied
    t = round(lay.params.wall_thickness / lay.resolution)
    k = (t + 1) // 2
    lo, hi = 0.9 - lay.resolution - 1e-9, 1.2 + lay.resolution + 1e-9
    for room in lay.rooms:
        if room.rect is None:
            continue
        r0, r1, c0, c1 = rect_cells(lay, room.rect)
        a, b, c, d = r0 - k, r1 - 1 + k, c0 - k, c1 - 1 + k
        ring = np.concatenate(
            [occ[a, c:d], occ[a:b, d], occ[b, d:c:-1], occ[b:a:-1, c]]
        )  # clockwise, each cell once
        free = ~ring
        assert free.any(), room.name
        # one contiguous opening (circularly)
        starts = np.flatnonzero(free & ~np.roll(free, 1))
        assert len(starts) == 1, (room.name, len(starts))
        width = free.sum() * lay.resolution
        assert lo <= width <= hi, (room.name, width)


@pytest.mark.parametrize("seed", SEEDS)
def test_door_scans(seed: int) -> None:
    lay = layout(seed)
    lo, hi = 0.9 - lay.resolution - 1e-9, 1.2 + lay.resolution + 1e-9
    for room in lay.rooms:
        door = room.door
        (cx, cy), (ux, uy) = door.center, door.along
        start, end = (cx - 1.5 * ux, cy - 1.5 * uy), (cx + 1.5 * ux, cy + 1.5 * uy)
        width, open_end = free_run(lay, start, end)
        assert not open_end, room.name
        assert lo <= width <= hi, (room.name, width)


@pytest.mark.parametrize("seed", SEEDS)
def test_corridor_widths(seed: int) -> None:
    lay = layout(seed)
    res = lay.resolution
    edt = ndimage.distance_transform_edt(~lay.occupied) * res
    names = {s.corridor for s in lay.corridor_sections}
    assert {"ward_corridor_a", "ward_corridor_b", "end_corridor"} <= names
    assert any(n.startswith("curve_") for n in names)
    assert any(n.startswith("cross_corridor_") for n in names)
    for sec in lay.corridor_sections:
        tol = (2.0 if sec.corridor.startswith("curve_") else 1.0) * res + 1e-9
        width, open_end = free_run(lay, sec.start, sec.end)
        assert not open_end, sec
        assert 1.8 - tol <= width <= 3.0 + tol, (sec.corridor, width)
        assert width == pytest.approx(sec.width, abs=tol)
        # the largest disk inscribed along the cross-section fits the corridor
        pts = np.linspace(sec.start, sec.end, 64)
        radii = [edt[to_cell(lay, x, y)] for x, y in pts]
        assert 2 * max(radii) <= 3.0 + 2 * res
    for sec in lay.cart_sections:  # (the far wall may have a door: the run is then longer)
        width, _ = free_run(lay, sec.start, sec.end)
        assert width >= 1.4 - res, (sec.corridor, width)


def rect_gap(a, b) -> float:
    dx = max(b[0] - a[2], a[0] - b[2], 0.0)
    dy = max(b[1] - a[3], a[1] - b[3], 0.0)
    return math.hypot(dx, dy)


@pytest.mark.parametrize("seed", SEEDS)
def test_furniture_leaves_passages(seed: int) -> None:
    lay = layout(seed)
    gap = lay.params.furniture_gap - 1e-6
    lobby_items = [f for f in lay.furniture if f.area == "lobby"]
    assert len(lobby_items) >= 5
    assert any(f.kind == "counter" for f in lay.furniture if f.area == "nurses_station")
    for area in ("lobby", "nurses_station"):
        ax0, ay0, ax1, ay1 = lay.areas[area]
        items = [f for f in lay.furniture if f.area == area]
        for i, a in enumerate(items):
            x0, y0, x1, y1 = a.rect
            for g in (x0 - ax0, ax1 - x1, y0 - ay0, ay1 - y1):
                assert g >= -1e-9 and (g < 1e-6 or g >= gap), (area, a, g)
            for b in items[i + 1 :]:
                if a.group != b.group:
                    assert rect_gap(a.rect, b.rect) >= gap, (a, b)
    # a 1.0 m wide body can reach every lobby spot that has room for it
    r0, r1, c0, c1 = rect_cells(lay, lay.areas["lobby"])
    edt = ndimage.distance_transform_edt(~lay.occupied) * lay.resolution
    roomy = edt[r0:r1, c0:c1] - lay.resolution / 2 >= 0.5 - lay.resolution
    _, n = ndimage.label(roomy)
    assert n == 1


def test_more_seeds_generate() -> None:
    # (no timing assertion; generation takes ~0.05-0.1 s per map at the defaults)
    for seed in range(10, 16):
        lay = generate_hospital_layout(seed)
        assert len(lay.rooms) >= 12
