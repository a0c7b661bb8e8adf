"""Tests for the ROS map_server loader/saver (ptdrl.envs.world.ros_map)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from conftest import compose_config
from PIL import Image

from ptdrl.envs.world.build import load_map
from ptdrl.envs.world.maps import MapError, OccupancyMap
from ptdrl.envs.world.ros_map import (
    RosMapMeta,
    load_ros_map,
    resample_occupancy,
    ros_cell_values,
    save_ros_map,
)

SHARED_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"

BASE_META = {
    "image": "map.pgm",
    "resolution": 0.05,
    "origin": [-1.0, 2.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}

# 5 rows x 6 cols, top row first: walls (0), free (254), unknown (205), a mid grey (128)
PIXELS = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [0, 254, 254, 205, 254, 0],
        [0, 254, 128, 254, 254, 0],
        [0, 254, 254, 254, 205, 0],
        [0, 0, 0, 0, 0, 0],
    ],
    dtype=np.uint8,
)


# --- helpers ---------------------------------------------------------------------------------


def write_p5(path: Path, pixels: np.ndarray) -> None:
    h, w = pixels.shape
    path.write_bytes(f"P5\n# test\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes())


def write_p2(path: Path, pixels: np.ndarray, maxval: int = 255) -> None:
    h, w = pixels.shape
    rows = [" ".join(str(int(v)) for v in row) + "  # row comment" for row in pixels]
    text = f"P2\n# a comment\n{w} {h}\n# another\n{maxval}\n" + "\n".join(rows) + "\n"
    path.write_text(text)


def write_yaml(path: Path, **overrides: object) -> Path:
    meta = {**BASE_META, **overrides}
    meta = {k: v for k, v in meta.items() if v is not None}
    path.write_text(yaml.safe_dump(meta))
    return path


def make_map(tmp_path: Path, pixels: np.ndarray = PIXELS, **overrides: object) -> Path:
    """Write ``map.pgm`` (P5) and ``map.yaml`` into tmp_path; returns the YAML path."""
    write_p5(tmp_path / "map.pgm", pixels)
    return write_yaml(tmp_path / "map.yaml", **overrides)


def read_pgm_p5(path: Path) -> np.ndarray:
    """Independent P5 reader (8-bit): ``[H, W]`` uint8, top row first."""
    data = path.read_bytes()
    header = re.sub(rb"#[^\n]*\n", b"\n", data[:200])
    magic, w, h, maxval = header.split()[:4]
    assert magic == b"P5" and int(maxval) == 255
    w, h = int(w), int(h)
    return np.frombuffer(data[-w * h :], dtype=np.uint8).reshape(h, w)


def meta(mode: str = "trinary", negate: bool = False, occ: float = 0.6, free: float = 0.2):
    return RosMapMeta(Path("x.pgm"), 0.05, (0.0, 0.0), negate, occ, free, mode)


# --- shared maps -----------------------------------------------------------------------------

SHARED = [
    # name, pixels, file resolution, origin
    ("aws_hospital", 800, 0.1, (-40.0, -40.0)),
    ("aws_small_house", 500, 0.05, (-12.5, -12.5)),
]


@pytest.mark.parametrize(("name", "pixels", "file_res", "origin"), SHARED)
def test_shared_map_loads(name: str, pixels: int, file_res: float, origin: tuple) -> None:
    yaml_path = SHARED_MAPS / name / "map.yaml"
    if not yaml_path.is_file():
        pytest.skip(f"shared map not found at {yaml_path} (expects shared/ beside the repo)")
    occ_map = load_ros_map(yaml_path)  # default 0.05 m
    size = pixels * file_res
    cells = round(size / 0.05)
    assert occ_map.shape == (cells, cells)
    assert occ_map.size_m == pytest.approx((size, size))
    assert occ_map.origin == pytest.approx(origin)
    assert occ_map.resolution == pytest.approx(0.05)
    assert occ_map.name == str(yaml_path)

    raw = read_pgm_p5(yaml_path.parent / "map.pgm")
    assert raw.shape == (pixels, pixels)
    free_frac = (~occ_map.occupied).sum().item() / occ_map.occupied.numel()
    assert 0.1 < free_frac < 0.5
    # free pixels are exactly the 254 ones (205 = unknown is just above free_thresh)
    assert free_frac == pytest.approx((raw == 254).mean())

    # vertical flip: a free pixel whose mirror image (top <-> bottom) is not free
    rows, cols = np.nonzero((raw == 254) & (raw[::-1] != 254))
    r, c = int(rows[0]), int(cols[0])
    centre = torch.tensor(
        [origin[0] + (c + 0.5) * file_res, origin[1] + (pixels - 1 - r + 0.5) * file_res]
    )
    assert not occ_map.is_occupied(centre).item()
    mirrored = torch.tensor([centre[0].item(), origin[1] + (r + 0.5) * file_res])
    assert occ_map.is_occupied(mirrored).item()

    native = load_ros_map(yaml_path, resolution=None)
    assert native.shape == (pixels, pixels)
    assert native.resolution == pytest.approx(file_res)
    assert torch.equal(native.occupied, torch.from_numpy(np.flipud(raw != 254).copy()))


# --- formats ---------------------------------------------------------------------------------


def expected_grid() -> np.ndarray:
    """Hand computation for PIXELS with thresholds 0.65/0.196, flipped to row 0 = lowest y."""
    return np.flipud(PIXELS != 254)  # 128: p = 0.498 -> unknown; 205: p = 0.19608 -> unknown


def test_p5_p2_png_identical(tmp_path: Path) -> None:
    grids = {}
    rgba = np.dstack([PIXELS] * 3 + [np.arange(PIXELS.size).reshape(PIXELS.shape) % 256])
    writers = {
        "p5.pgm": lambda p: write_p5(p, PIXELS),
        "p2.pgm": lambda p: write_p2(p, PIXELS),
        "p2_15.pgm": lambda p: write_p2(p, PIXELS // 17, maxval=15),
        "gray.png": lambda p: Image.fromarray(PIXELS, mode="L").save(p),
        "rgb.png": lambda p: Image.fromarray(np.dstack([PIXELS] * 3)).save(p),
        "rgba.png": lambda p: Image.fromarray(rgba.astype(np.uint8), mode="RGBA").save(p),
    }
    for image, write in writers.items():
        folder = tmp_path / image.replace(".", "_")
        folder.mkdir()
        write(folder / image)
        occ_map = load_ros_map(write_yaml(folder / "map.yaml", image=image), resolution=None)
        grids[image] = occ_map.occupied.numpy()
    # maxval 15 quantises: 254 -> 14/15*255 = 238 (free), 205 -> 204 (p = 0.2, unknown), 128 -> 119
    for image, grid in grids.items():
        np.testing.assert_array_equal(grid, expected_grid(), err_msg=image)


def test_p2_maxval_rescaled(tmp_path: Path) -> None:
    write_p2(tmp_path / "a.pgm", np.array([[0, 5, 15], [15, 15, 15]]), maxval=15)
    yaml_path = write_yaml(tmp_path / "a.yaml", image="a.pgm", occupied_thresh=0.9)
    grid = load_ros_map(yaml_path, resolution=None).occupied.numpy()
    # 5/15 -> 85: p = 0.667 (unknown); 15/15 -> 255: free; 0 -> occupied
    np.testing.assert_array_equal(grid, [[False, False, False], [True, True, False]])


def test_rgb_channels_averaged(tmp_path: Path) -> None:
    rgb = np.array([[[255, 255, 240], [255, 0, 0], [200, 210, 220]]] * 2, dtype=np.uint8)
    Image.fromarray(rgb).save(tmp_path / "c.png")
    yaml_path = write_yaml(tmp_path / "c.yaml", image="c.png", free_thresh=0.2)
    # means 250 (p = 0.0196, free), 85 (p = 0.667, occupied), 210 (p = 0.176, free)
    grid = load_ros_map(yaml_path, resolution=None).occupied.numpy()
    np.testing.assert_array_equal(grid, [[False, True, False]] * 2)


def test_absolute_image_path(tmp_path: Path) -> None:
    write_p5(tmp_path / "elsewhere.pgm", PIXELS)
    (tmp_path / "sub").mkdir()
    yaml_path = write_yaml(tmp_path / "sub" / "m.yaml", image=str(tmp_path / "elsewhere.pgm"))
    np.testing.assert_array_equal(
        load_ros_map(yaml_path, resolution=None).occupied.numpy(), expected_grid()
    )


# --- semantics -------------------------------------------------------------------------------


def test_negate(tmp_path: Path) -> None:
    yaml_path = make_map(tmp_path, 255 - PIXELS, negate=1)
    grid = load_ros_map(yaml_path, resolution=None).occupied.numpy()
    np.testing.assert_array_equal(grid, expected_grid())
    # negate: white (255) is occupied, black (0) free
    values = ros_cell_values(np.array([[0.0, 255.0]]), meta(negate=True))
    np.testing.assert_array_equal(values, [[0, 100]])


def test_trinary_thresholds_at_boundaries() -> None:
    # occupied_thresh 0.6 <-> x = 102 exactly (p = 153/255); free_thresh 0.2 <-> x = 204
    x = np.array([[0, 101, 102, 103, 203, 204, 205, 255]], dtype=np.float64)
    # x=101: p=0.6039 > 0.6 -> 100; x=102: p == 0.6, not > -> unknown; x=204: p == 0.2,
    # not < -> unknown; x=205: p=0.196 < 0.2 -> free
    expected = [[100, 100, -1, -1, -1, -1, 0, 0]]
    np.testing.assert_array_equal(ros_cell_values(x, meta()), expected)


def test_trinary_load_unknown_is_occupied(tmp_path: Path) -> None:
    pixels = np.array([[0, 101, 102, 204, 205, 255]] * 2, dtype=np.uint8)
    yaml_path = make_map(tmp_path, pixels, occupied_thresh=0.6, free_thresh=0.2)
    grid = load_ros_map(yaml_path, resolution=None).occupied.numpy()
    np.testing.assert_array_equal(grid, [[True, True, True, True, False, False]] * 2)


def test_scale_mode() -> None:
    # p between 0.2 and 0.6: value = floor(99 * (p - 0.2) / 0.4)
    x = np.array([[0.0, 102.0, 153.0, 204.0, 255.0]])  # p = 1, 0.6, 0.4, 0.2, 0
    np.testing.assert_array_equal(ros_cell_values(x, meta("scale")), [[100, 99, 49, 0, 0]])


def test_scale_and_raw_load(tmp_path: Path) -> None:
    # scale: 153 -> 49 (free), 140 -> p=0.451 -> floor(62.1)=62 (occupied)
    pixels = np.array([[153, 140, 255]] * 2, dtype=np.uint8)
    yaml_path = make_map(tmp_path, pixels, mode="scale", occupied_thresh=0.6, free_thresh=0.2)
    grid = load_ros_map(yaml_path, resolution=None).occupied.numpy()
    np.testing.assert_array_equal(grid, [[False, True, False]] * 2)
    # raw: the pixel is the value; > 100 is unknown; >= 50 occupied
    pixels = np.array([[0, 49, 50, 100, 101, 255]] * 2, dtype=np.uint8)
    yaml_path = make_map(tmp_path, pixels, mode="raw", negate=1)  # negate ignored in raw
    grid = load_ros_map(yaml_path, resolution=None).occupied.numpy()
    np.testing.assert_array_equal(grid, [[False, False, True, True, True, True]] * 2)


# --- resampling ------------------------------------------------------------------------------


def brute_resample(occ: np.ndarray, src: float, dst: float) -> np.ndarray:
    """Reference: loop over target cells and test metric overlap with every source cell."""
    h, w = occ.shape
    ho, wo = int(np.ceil(h * src / dst - 1e-6)), int(np.ceil(w * src / dst - 1e-6))
    out = np.zeros((ho, wo), dtype=bool)
    for i in range(ho):
        for j in range(wo):
            y0, y1, x0, x1 = i * dst, (i + 1) * dst, j * dst, (j + 1) * dst
            rows = [r for r in range(h) if r * src < y1 - 1e-9 and (r + 1) * src > y0 + 1e-9]
            cols = [c for c in range(w) if c * src < x1 - 1e-9 and (c + 1) * src > x0 + 1e-9]
            beyond = y1 > h * src + 1e-9 or x1 > w * src + 1e-9
            out[i, j] = beyond or occ[np.ix_(rows, cols)].any()
    return out


@pytest.mark.parametrize("dst", [0.05, 0.1, 0.12, 0.15, 0.2, 0.025, 0.0125, 0.03])
def test_resample_matches_reference(dst: float) -> None:
    occ = np.random.default_rng(0).random((13, 17)) < 0.08
    np.testing.assert_array_equal(
        resample_occupancy(occ, 0.05, dst), brute_resample(occ, 0.05, dst)
    )


def test_upsample_integer_factor_is_repetition() -> None:
    occ = np.random.default_rng(1).random((7, 9)) < 0.3
    up = resample_occupancy(occ, 0.1, 0.025)
    np.testing.assert_array_equal(up, np.repeat(np.repeat(occ, 4, axis=0), 4, axis=1))


@pytest.mark.parametrize("dst", [0.1, 0.12, 0.2, 0.35])
def test_downsampling_keeps_one_pixel_wall(tmp_path: Path, dst: float) -> None:
    pixels = np.full((40, 40), 254, dtype=np.uint8)
    pixels[:, 13] = 0  # vertical wall, one pixel (5 cm) thick, at x in [0.65, 0.70) m
    pixels[7, :] = 0  # horizontal wall
    occ_map = load_ros_map(make_map(tmp_path, pixels, origin=[0.0, 0.0, 0.0]), resolution=dst)
    grid = occ_map.occupied.numpy()
    col = int(np.floor(0.675 / dst))  # target column holding the wall's centre
    assert grid[:, col].all()
    wall_y = (40 - 1 - 7 + 0.5) * 0.05  # image row 7 from the top -> grid row 32's centre
    assert grid[int(np.floor(wall_y / dst)), :].all()
    # the wall does not block everything: free space on both sides survives
    assert (~grid[:, :col]).any() and (~grid[:, col + 1 :]).any()
    assert occ_map.size_m[0] >= 2.0 - 1e-9


# --- errors ----------------------------------------------------------------------------------


def assert_map_error(yaml_path: Path, *words: str, resolution: float | None = None) -> None:
    with pytest.raises(MapError) as info:
        load_ros_map(yaml_path, resolution=resolution)
    msg = str(info.value)
    assert yaml_path.name in msg, msg
    for word in words:
        assert word in msg, msg


def test_missing_yaml(tmp_path: Path) -> None:
    assert_map_error(tmp_path / "nope.yaml", "not found")


def test_bad_yaml(tmp_path: Path) -> None:
    (tmp_path / "bad.yaml").write_text("image: [unclosed\n")
    assert_map_error(tmp_path / "bad.yaml", "YAML")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    assert_map_error(tmp_path / "list.yaml", "mapping")


@pytest.mark.parametrize(
    "field", ["resolution", "image", "origin", "occupied_thresh", "free_thresh"]
)
def test_missing_field(tmp_path: Path, field: str) -> None:
    assert_map_error(make_map(tmp_path, **{field: None}), field, "missing")


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"resolution": 0}, "resolution"),
        ({"resolution": -0.05}, "resolution"),
        ({"resolution": "abc"}, "resolution"),
        ({"occupied_thresh": 1.5}, "occupied_thresh"),
        ({"free_thresh": -0.1}, "free_thresh"),
        ({"free_thresh": 0.7}, "free_thresh"),
        ({"free_thresh": 0.65}, "free_thresh"),
        ({"origin": [0.0, 0.0, 0.3]}, "origin"),
        ({"origin": [0.0]}, "origin"),
        ({"negate": 2}, "negate"),
        ({"mode": "fancy"}, "mode"),
    ],
)
def test_bad_field(tmp_path: Path, overrides: dict, field: str) -> None:
    assert_map_error(make_map(tmp_path, **overrides), field)


def test_a_map_too_large_or_too_far_from_its_origin_is_refused(tmp_path: Path) -> None:
    """6 x 5 px at 1 m/px resampled to 0.0013 m: 4,616 x 3,847 = 17,757,752 cells > 16 M,
    refused before resampling (to 0.05 m: 120 x 100, loaded). A map reaching 1,000.25 m from
    the frame's origin is refused, one reaching 999 m is not."""
    big = make_map(tmp_path, resolution=1.0, origin=[0.0, 0.0, 0.0])
    assert load_ros_map(big, resolution=0.05).shape == (100, 120)
    assert_map_error(big, "resolution", "17,757,752 cells", resolution=0.0013)
    load_ros_map(make_map(tmp_path, origin=[998.7, 0.0, 0.0]), resolution=0.05)  # to 999.0 m
    far = make_map(tmp_path, origin=[0.0, -1000.25, 0.0])  # 5 rows x 0.05 m: -1000.25 .. -1000.0
    assert_map_error(far, "origin", "1000.25 m", resolution=0.05)
    utm = make_map(tmp_path, origin=[500000.0, 5000000.0, 0.0])
    assert_map_error(utm, "origin", "float32", resolution=0.05)


def test_bad_requested_resolution(tmp_path: Path) -> None:
    assert_map_error(make_map(tmp_path), "resolution", resolution=0.0)
    assert_map_error(make_map(tmp_path), "resolution", resolution=-1.0)


def test_missing_image(tmp_path: Path) -> None:
    yaml_path = write_yaml(tmp_path / "m.yaml", image="ghost.pgm")
    assert_map_error(yaml_path, "image", "ghost.pgm")


def test_unreadable_image(tmp_path: Path) -> None:
    (tmp_path / "junk.pgm").write_bytes(b"this is not an image at all")
    assert_map_error(write_yaml(tmp_path / "m.yaml", image="junk.pgm"), "image", "junk.pgm")
    (tmp_path / "short.pgm").write_bytes(b"P5\n10 10\n255\n" + bytes(5))  # truncated data
    assert_map_error(write_yaml(tmp_path / "m.yaml", image="short.pgm"), "image", "short.pgm")


def test_too_small_grid(tmp_path: Path) -> None:
    assert_map_error(make_map(tmp_path, np.full((1, 5), 254, dtype=np.uint8)), "image", "2x2")
    assert_map_error(make_map(tmp_path), "image", "2x2", resolution=1.0)


def test_no_free_space(tmp_path: Path) -> None:
    assert_map_error(make_map(tmp_path, np.full((4, 4), 205, dtype=np.uint8)), "no free space")


# --- save ------------------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path: Path) -> None:
    occ = np.random.default_rng(2).random((23, 31)) < 0.3
    occ[0, 0] = True
    occ[-1, 0] = False  # top-left of the image is free, bottom-left occupied
    original = OccupancyMap.from_occupancy(occ, 0.07, (-1.3, 2.45), name="orig")
    yaml_path = tmp_path / "out" / "gen.yaml"
    save_ros_map(original, yaml_path)

    raw = read_pgm_p5(tmp_path / "out" / "gen.pgm")
    assert raw.shape == (23, 31)
    assert set(np.unique(raw)) <= {0, 254}
    assert raw[0, 0] == 254 and raw[-1, 0] == 0  # top row first
    data = yaml.safe_load(yaml_path.read_text())
    assert data["image"] == "gen.pgm" and data["origin"] == [-1.3, 2.45, 0.0]

    loaded = load_ros_map(yaml_path, resolution=None)
    assert torch.equal(loaded.occupied, original.occupied)
    assert loaded.resolution == original.resolution
    assert loaded.origin == original.origin
    assert loaded.name == str(yaml_path)


# --- map semantics: unknown_is, outside_is ----------------------------------------------------


def map_cfg(yaml_path: Path, **overrides: object) -> dict:
    cfg = compose_config("nav", [f"map.path={yaml_path}", "map=aws_small_house"])["map"]
    return {**cfg, "path": str(yaml_path), "resolution": 0.05, **overrides}


def test_unknown_is_free_frees_exactly_the_unknown_pixels(tmp_path: Path) -> None:
    yaml_path = make_map(tmp_path)
    occupied = load_map(map_cfg(yaml_path)).occupied.numpy()
    free = load_map(map_cfg(yaml_path, unknown_is="free")).occupied.numpy()
    unknown = np.flipud(PIXELS == 205)  # rows bottom-up; 128 (p = 0.498) is unknown too
    unknown |= np.flipud(PIXELS == 128)
    np.testing.assert_array_equal(occupied, np.flipud(PIXELS != 254))
    np.testing.assert_array_equal(free, occupied & ~unknown)


def test_outside_is_free_adds_a_free_ring_and_moves_the_origin(tmp_path: Path) -> None:
    """A 2 x 2 m field of free pixels with no wall: by default its edge is a wall (the distance
    field treats what lies past the array as occupied); with outside_is free, a 1 m ring of
    free ground surrounds it (20 cells at 0.05 m), whose outer edge ends the world."""
    yaml_path = make_map(tmp_path, np.full((40, 40), 254, np.uint8), origin=[0.0, 0.0, 0.0])
    closed = load_map(map_cfg(yaml_path))
    opened = load_map(map_cfg(yaml_path, outside_is="free", outside_margin=1.0))
    assert closed.occupied.shape == (40, 40) and opened.occupied.shape == (80, 80)
    assert opened.origin == pytest.approx((-1.0, -1.0))
    assert not bool(opened.occupied.any())
    edge = torch.tensor([[1.0, 0.025]])  # the centre of a cell on the field's lower edge
    sdf_closed = float(closed.distance(edge)[0][0])
    sdf_open = float(opened.distance(edge)[0][0])
    assert sdf_closed == pytest.approx(0.025, abs=0.01)  # the array's edge: 0.025 m below
    assert sdf_open == pytest.approx(1.025, abs=0.03)  # the ring's edge: 1 m further
    assert bool(opened.is_occupied(torch.tensor([[1.0, -0.5]]))[0]) is False


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("unknown_is", "maybe", r"field 'unknown_is' must be one of \('occupied', 'free'\)"),
        ("outside_is", "wall", r"field 'outside_is' must be one of"),
        ("outside_margin", 0.0, r"field 'outside_margin' must be > 0 m, got 0.0"),
        ("num_goals", 1, r"field 'num_goals' must be >= 2 goal places"),
    ],
)
def test_bad_map_semantics_are_refused(tmp_path: Path, key: str, value, message: str) -> None:
    with pytest.raises(MapError, match=message):
        load_map(map_cfg(make_map(tmp_path), **{key: value}))


def test_planning_needs_cells_finer_than_the_clearance_and_room_for_it(tmp_path: Path) -> None:
    """A 2 m x 2 m free room (walls outside): planning cells of 0.35 m are coarser than the
    paths' 0.3 m clearance (refused); 0.1 m cells plan; a clearance of 1.1 m leaves no cell
    centre 1.1 m from every wall, the error names the key."""
    from ptdrl.envs.world.build import plan_fields

    room = make_map(tmp_path, np.full((40, 40), 254, np.uint8), origin=[0.0, 0.0, 0.0])
    cfg = compose_config("nav", ["map=aws_small_house", f"map.path={room}", "map.num_goals=2"])
    occ = load_map(cfg["map"])
    with pytest.raises(MapError, match=r"'planning_resolution' 0.35 m is coarser than .*\(0.3 m"):
        plan_fields(occ, {**cfg["map"], "planning_resolution": 0.35}, 0.2)
    with pytest.raises(MapError, match=r"at least 1.1 m from obstacles \(map.planning_clearance"):
        plan_fields(occ, {**cfg["map"], "planning_clearance": 1.1}, 0.2)


@pytest.mark.parametrize("name", ["aws_hospital", "aws_small_house"])
def test_shipped_maps_are_the_shared_ones_and_load_by_name(name: str) -> None:
    """``map=<name>`` reads ``pkg://<name>/map.yaml`` (ptdrl/maps/), byte-for-byte the project's
    shared copy, whatever the working directory."""
    from ptdrl.envs.world.build import PACKAGE_MAPS

    for f in (SHARED_MAPS / name).iterdir():
        assert (PACKAGE_MAPS / name / f.name).read_bytes() == f.read_bytes(), f.name
    cfg = compose_config("nav", [f"map={name}"])["map"]
    assert cfg["path"] == f"pkg://{name}/map.yaml"
    shipped = load_map(cfg)
    shared = load_map({**cfg, "path": str(SHARED_MAPS / name / "map.yaml")})
    assert torch.equal(shipped.occupied, shared.occupied) and shipped.origin == shared.origin
