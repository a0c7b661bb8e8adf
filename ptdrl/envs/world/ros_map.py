"""Load and save ROS ``map_server`` maps (YAML + PGM/PNG image) as :class:`OccupancyMap`.

Pixel interpretation follows the ROS ``map_server`` documentation: a pixel value ``x`` in
``0..255`` (channels averaged, alpha ignored) becomes ``p = (255 - x) / 255`` (``negate: 0``) or
``p = x / 255`` (``negate: 1``); ``p > occupied_thresh`` is occupied, ``p < free_thresh`` is
free, anything else unknown. The ROS cell value (``-1`` unknown, ``0..100``) is then binarised:
a cell is occupied when it is unknown or its value is at least 50. Images are stored top row
first; the grid has row 0 at the lowest y, so images are flipped on load and on save.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from ptdrl.envs.world.maps import MapError, OccupancyMap

MODES = ("trinary", "scale", "raw")
OCCUPIED_VALUE = 50  # ROS cell values >= this (or unknown, -1) count as occupied
_EPS = 1e-6  # tolerance in source cells when matching cell edges while resampling
# Guards on what a building map can be (not tunables: a map beyond them is refused, naming why).
# Cells of the simulation grid: its distance fields, ray tables and the 48 goal fields of the
# planning grid take ~1 GB at 16 M cells (200 m x 200 m at 0.05 m); a map saved at 1 m/px and
# resampled to 0.05 m asked for 100 M cells and 17 GB before this check.
MAX_GRID_CELLS = 16_000_000
# Positions are float32: 1 km from the frame's origin one step is 6e-5 m; in UTM coordinates
# (~5e6 m) it is 0.5 m, and a robot at 0.3 m/s never moves.
MAX_COORDINATE_M = 1000.0


@dataclass(frozen=True)
class RosMapMeta:
    """The fields of a ``map_server`` YAML file, validated.

    Attributes:
        image: absolute-or-cwd-relative path of the image file.
        resolution: metres per pixel of the image.
        origin: world ``(x, y)`` in metres of the lower-left pixel's lower-left corner.
        negate: whether white means occupied.
        occupied_thresh, free_thresh: occupancy probability thresholds in ``[0, 1]``.
        mode: ``"trinary"``, ``"scale"`` or ``"raw"``.
    """

    image: Path
    resolution: float
    origin: tuple[float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str = "trinary"


# --- YAML ----------------------------------------------------------------------------------


def _field_error(yaml_path: Path, name: str, problem: str) -> MapError:
    """A MapError naming the YAML file and the field."""
    return MapError(f"{yaml_path}: field '{name}' {problem}")


def _read_yaml(yaml_path: Path) -> dict[str, Any]:
    """Parse the YAML file into a mapping, or raise MapError."""
    if not yaml_path.is_file():
        raise MapError(f"{yaml_path}: map YAML file not found")
    try:
        data = yaml.safe_load(yaml_path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise MapError(f"{yaml_path}: not valid YAML: {err}") from err
    if not isinstance(data, dict):
        raise MapError(
            f"{yaml_path}: expected a mapping of map_server fields, got {type(data).__name__}"
        )
    return data


def _number(data: dict[str, Any], name: str, yaml_path: Path) -> float:
    """The finite number in field ``name`` (required)."""
    if name not in data or data[name] is None:
        raise _field_error(yaml_path, name, "is missing")
    value = data[name]
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise _field_error(yaml_path, name, f"must be a number, got {value!r}")
    try:
        out = float(value)
    except ValueError as err:
        raise _field_error(yaml_path, name, f"must be a number, got {value!r}") from err
    if not math.isfinite(out):
        raise _field_error(yaml_path, name, f"must be finite, got {value!r}")
    return out


def _origin(data: dict[str, Any], yaml_path: Path) -> tuple[float, float]:
    """``(x, y)`` from field ``origin: [x, y, yaw]``; a non-zero yaw is not supported."""
    value = data.get("origin")
    if value is None:
        raise _field_error(yaml_path, "origin", "is missing")
    if not isinstance(value, list | tuple) or len(value) not in (2, 3):
        raise _field_error(yaml_path, "origin", f"must be [x, y, yaw], got {value!r}")
    xyz = [_number({"origin": v}, "origin", yaml_path) for v in value]
    if len(xyz) == 3 and abs(xyz[2]) > 1e-9:
        raise _field_error(
            yaml_path, "origin", f"has yaw {xyz[2]} rad; rotated maps are not supported"
        )
    return (xyz[0], xyz[1])


def _negate(data: dict[str, Any], yaml_path: Path) -> bool:
    """Field ``negate`` (0/1 or a bool; 0 when absent)."""
    value = data.get("negate", 0)
    if value not in (0, 1):  # True/False compare equal to 1/0
        raise _field_error(yaml_path, "negate", f"must be 0 or 1, got {value!r}")
    return bool(value)


def _mode(data: dict[str, Any], yaml_path: Path) -> str:
    """Field ``mode`` (``trinary`` when absent)."""
    value = data.get("mode", "trinary")
    if value not in MODES:
        raise _field_error(yaml_path, "mode", f"must be one of {MODES}, got {value!r}")
    return str(value)


def _image_path(data: dict[str, Any], yaml_path: Path) -> Path:
    """Field ``image``, resolved relative to the YAML file's folder unless absolute."""
    value = data.get("image")
    if value is None:
        raise _field_error(yaml_path, "image", "is missing")
    if not isinstance(value, str) or not value:
        raise _field_error(yaml_path, "image", f"must be a file path, got {value!r}")
    image = Path(value).expanduser()
    return image if image.is_absolute() else yaml_path.parent / image


def read_ros_map_yaml(yaml_path: str | Path) -> RosMapMeta:
    """Read and validate a ``map_server`` YAML file; raises MapError naming file and field."""
    path = Path(yaml_path)
    data = _read_yaml(path)
    resolution = _number(data, "resolution", path)
    if resolution <= 0:
        raise _field_error(path, "resolution", f"must be positive, got {resolution}")
    thresholds = {}
    for name in ("occupied_thresh", "free_thresh"):
        thresholds[name] = _number(data, name, path)
        if not 0.0 <= thresholds[name] <= 1.0:
            raise _field_error(path, name, f"must be in [0, 1], got {thresholds[name]}")
    if thresholds["free_thresh"] >= thresholds["occupied_thresh"]:
        raise _field_error(
            path,
            "free_thresh",
            f"({thresholds['free_thresh']}) must be below occupied_thresh "
            f"({thresholds['occupied_thresh']})",
        )
    return RosMapMeta(
        image=_image_path(data, path),
        resolution=resolution,
        origin=_origin(data, path),
        negate=_negate(data, path),
        occupied_thresh=thresholds["occupied_thresh"],
        free_thresh=thresholds["free_thresh"],
        mode=_mode(data, path),
    )


# --- image ---------------------------------------------------------------------------------


def _to_gray(im: Image.Image) -> np.ndarray:
    """Pillow image -> ``[H, W]`` float64 gray in ``0..255`` (channels averaged, alpha ignored)."""
    if im.mode.startswith("I"):  # 16-bit PGM/PNG: Pillow scales to 0..65535
        return np.asarray(im, dtype=np.float64) * (255.0 / 65535.0)
    if im.mode not in ("L", "LA", "RGB", "RGBA", "RGBX"):
        im = im.convert("RGBA")  # "1", palette, CMYK, ...
    arr = np.asarray(im, dtype=np.float64)
    if arr.ndim == 2:
        return arr
    return arr[..., :1].mean(-1) if im.mode == "LA" else arr[..., :3].mean(-1)


def read_map_image(image_path: Path, yaml_path: Path) -> np.ndarray:
    """Image pixels ``[H, W]`` float64 in ``0..255``, top row first (PGM P2/P5, PNG, ...)."""
    if not image_path.is_file():
        raise _field_error(yaml_path, "image", f"points to {image_path}, which does not exist")
    try:
        with Image.open(image_path) as im:
            im.load()
            gray = _to_gray(im)
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as err:
        raise _field_error(yaml_path, "image", f"cannot read image {image_path}: {err}") from err
    if gray.ndim != 2 or gray.size == 0:
        raise _field_error(yaml_path, "image", f"image {image_path} has no pixels")
    return gray


# --- pixel semantics -----------------------------------------------------------------------


def ros_cell_values(gray: np.ndarray, meta: RosMapMeta) -> np.ndarray:
    """ROS ``OccupancyGrid`` values ``[H, W]`` int16 (``-1`` unknown, ``0..100``) from pixels.

    ``gray`` is ``[H, W]`` in ``0..255``. ``trinary``: 100/0/-1 by the thresholds. ``scale``:
    between the thresholds ``floor(99 * (p - free) / (occupied - free))``. ``raw``: the pixel
    value itself, ``-1`` above 100 (negate is not applied, as in the ROS docs and Nav2; ROS 1's
    ``image_loader.cpp`` applies it first and stores values above 100 as they are).
    """
    if meta.mode == "raw":
        x = np.rint(gray)
        return np.where(x <= 100, x, -1).astype(np.int16)
    p = gray / 255.0 if meta.negate else (255.0 - gray) / 255.0
    if meta.mode == "scale":
        ratio = (p - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh)
        between = np.floor(99.0 * ratio)
    else:
        between = np.full_like(p, -1.0)
    values = np.where(p > meta.occupied_thresh, 100.0, np.where(p < meta.free_thresh, 0, between))
    return values.astype(np.int16)


def occupied_from_values(values: np.ndarray, unknown_occupied: bool = True) -> np.ndarray:
    """ROS cell values -> ``[H, W]`` bool occupied; unknown (``-1``) counts as occupied unless
    ``unknown_occupied`` is False (``map.unknown_is: free``)."""
    return ((values < 0) & unknown_occupied) | (values >= OCCUPIED_VALUE)


# --- resampling ----------------------------------------------------------------------------


def _spans(n_src: int, ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per target cell along one axis: first and end (exclusive) source index it overlaps, and
    whether it reaches past the source grid. ``ratio`` = target / source cell size."""
    n_out = max(1, math.ceil(n_src / ratio - _EPS))
    j = np.arange(n_out, dtype=np.float64)
    start = np.floor(j * ratio + _EPS).astype(np.int64).clip(0, n_src - 1)
    end = np.ceil((j + 1) * ratio - _EPS).astype(np.int64)
    beyond = end > n_src
    end = np.maximum(end, start + 1).clip(max=n_src)
    return start, end, beyond


def resample_occupancy(
    occupied: np.ndarray, src_res: float, dst_res: float, beyond_occupied: bool = True
) -> np.ndarray:
    """Resample a ``[H, W]`` bool grid from ``src_res`` to ``dst_res`` metres per cell.

    The output ``[ceil(H*src/dst), ceil(W*src/dst)]`` keeps the lower-left corner; a target
    cell is occupied if any source cell it overlaps is occupied, or if it reaches past the
    source extent and ``beyond_occupied`` (off the map counts as occupied unless
    ``map.outside_is: free``). Integer upsampling is plain repetition.
    """
    if abs(dst_res / src_res - 1.0) < 1e-9:
        return occupied.copy()
    ratio = dst_res / src_res
    r0, r1, r_out = _spans(occupied.shape[0], ratio)
    c0, c1, c_out = _spans(occupied.shape[1], ratio)
    integral = np.zeros((occupied.shape[0] + 1, occupied.shape[1] + 1), dtype=np.int64)
    integral[1:, 1:] = occupied.astype(np.int64).cumsum(0).cumsum(1)
    counts = integral[r1][:, c1] - integral[r0][:, c1] - integral[r1][:, c0] + integral[r0][:, c0]
    beyond = (r_out[:, None] | c_out[None, :]) & beyond_occupied
    return (counts > 0) | beyond


# --- public API ----------------------------------------------------------------------------


def load_ros_map(
    yaml_path: str | Path,
    resolution: float | None = 0.05,
    unknown_occupied: bool = True,
    outside_occupied: bool = True,
) -> OccupancyMap:
    """Load a ROS ``map_server`` map, resampled to ``resolution`` metres (None: the file's).

    The origin (lower-left corner, metres) is kept; the map's ``name`` is the YAML path.
    ``unknown_occupied`` / ``outside_occupied``: whether unknown pixels / the part of an edge
    cell past the image count as occupied (``map.unknown_is``, ``map.outside_is``).
    Raises MapError, naming the YAML file and the field, on any invalid input.
    """
    path = Path(yaml_path)
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        raise _field_error(path, "resolution", f"(requested) must be positive, got {resolution}")
    meta = read_ros_map_yaml(path)
    gray = read_map_image(meta.image, path)
    res = meta.resolution if resolution is None else float(resolution)
    _check_extent(path, gray.shape, meta, res)
    occupied = np.flipud(occupied_from_values(ros_cell_values(gray, meta), unknown_occupied))
    occupied = resample_occupancy(occupied, meta.resolution, res, outside_occupied)
    if min(occupied.shape) < 2:  # the distance-field gradient needs 2 cells per axis
        raise _field_error(
            path, "image", f"gives a {occupied.shape} grid at {res} m; need at least 2x2 cells"
        )
    return OccupancyMap.from_occupancy(occupied, res, meta.origin, name=str(path))


def _check_extent(path: Path, shape: tuple[int, ...], meta: RosMapMeta, res: float) -> None:
    """``MapError`` for a map whose grid at ``res`` m would exceed :data:`MAX_GRID_CELLS`, or
    that reaches farther than :data:`MAX_COORDINATE_M` from its frame's origin."""
    h_m, w_m = shape[0] * meta.resolution, shape[1] * meta.resolution
    cells = math.ceil(h_m / res) * math.ceil(w_m / res)
    if cells > MAX_GRID_CELLS:
        raise _field_error(
            path,
            "resolution",
            f"{meta.resolution} m/px makes the {shape[1]} x {shape[0]} px image {w_m:g} m x "
            f"{h_m:g} m: {cells:,} cells at map.resolution {res} m, more than "
            f"{MAX_GRID_CELLS:,}; check the file's resolution, or coarsen map.resolution",
        )
    x0, y0 = meta.origin
    reach = max(abs(x0), abs(y0), abs(x0 + w_m), abs(y0 + h_m))
    if reach > MAX_COORDINATE_M:
        raise _field_error(
            path,
            "origin",
            f"{list(meta.origin)} puts the map up to {reach:g} m from its frame's origin, beyond "
            f"{MAX_COORDINATE_M:g} m: positions are float32 (their step there is "
            f"{reach * 2**-23:.1g} m); move the origin near the map (e.g. [0, 0, 0])",
        )


def save_ros_map(occ_map: OccupancyMap, yaml_path: str | Path) -> None:
    """Write ``occ_map`` as a trinary ROS map: ``<stem>.pgm`` (P5, occupied 0, free 254, top row
    first) beside ``yaml_path``, and the YAML (``negate: 0``, thresholds 0.65 / 0.196)."""
    path = Path(yaml_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = path.with_suffix(".pgm")
    occupied = occ_map.occupied.detach().cpu().numpy().astype(bool)
    pixels = np.where(np.flipud(occupied), 0, 254).astype(np.uint8)
    h, w = pixels.shape
    header = f"P5\n# CREATOR: ptdrl save_ros_map {occ_map.resolution:.6g} m/pix\n{w} {h}\n255\n"
    image.write_bytes(header.encode("ascii") + pixels.tobytes())
    meta = {
        "image": image.name,
        "mode": "trinary",
        "resolution": float(occ_map.resolution),
        "origin": [float(occ_map.origin[0]), float(occ_map.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    path.write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))
