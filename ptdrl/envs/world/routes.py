"""Fixed routes that come with a map (``map.routes``): start pose, goal, goal tolerance, time limit.

A map may ship its routes in a sidecar file instead of having them sampled (a BARN world's
``world_N.json``). The file holds one route object or ``{"routes": [route, ...]}``; a route is::

    {"start": {"x": 3.25, "y": 4.0, "yaw": 1.57},    # m, m, rad (map frame)
     "goal": {"x": 3.25, "y": 14.0},                  # m
     "goal_tolerance_m": 1.0,                         # arrival distance (m)
     "time_limit_s": 100.0,                           # s: the episode's time-out
     "barn_optimal_time_s": 6.2}                      # optional: BARN's T_opt (s), for the score

Other keys are ignored. JSON (``.json``) or YAML (``.yaml``, ``.yml``). Every number is checked
(present, finite, positive where it must be; the yaw within ±2π, the time limit at least the
optimal time) with an error that names the file and the field; the world checks each route
against its map (:meth:`ptdrl.envs.world.world.World._check_fixed_routes`).
With ``R`` routes, env ``i`` of a batch always takes route ``i mod R``
(:meth:`FixedRoutes.env_routes`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml

from ptdrl.envs.world.maps import MapError

AUTO = "auto"  # map.routes: the sidecar <map stem>.json beside the map's YAML, if there is one
SIDECAR_SUFFIX = ".json"


@dataclass(frozen=True)
class FixedRoutes:
    """``R`` fixed routes: ``start [R, 2]`` (m), ``yaw [R]`` (rad), ``goal [R, 2]`` (m),
    ``goal_tolerance [R]`` (m), ``time_limit_s [R]`` (s), ``optimal_time_s [R]`` (s, BARN's
    T_opt; NaN where the file gives none), all float32; ``source``: the file, for messages."""

    start: torch.Tensor
    yaw: torch.Tensor
    goal: torch.Tensor
    goal_tolerance: torch.Tensor
    time_limit_s: torch.Tensor
    optimal_time_s: torch.Tensor
    source: str

    def __len__(self) -> int:
        return int(self.start.shape[0])

    def to(self, device: torch.device | str) -> FixedRoutes:
        """A copy with every tensor on ``device``."""
        move = {k: getattr(self, k).to(device) for k in _TENSORS}
        return FixedRoutes(**move, source=self.source)

    def env_routes(self, batch_size: int) -> torch.Tensor:
        """Route index ``[B]`` (int64) of each env of a batch: env ``i`` takes route ``i mod R``."""
        return torch.arange(batch_size, device=self.start.device) % len(self)


_TENSORS = ("start", "yaw", "goal", "goal_tolerance", "time_limit_s", "optimal_time_s")


def routes_file(value: str | None, map_file: Path | None) -> Path | None:
    """The routes file that the config value ``map.routes`` names: ``None`` for ``null`` (routes
    are sampled); for ``auto``, ``<map stem>.json`` beside ``map_file`` (the map's YAML) if it
    exists, else ``None``; otherwise the path itself (relative: to the working directory).
    Raises ``MapError`` naming the key and its value when that file does not exist."""
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise MapError(
            f"config 'map': field 'routes' must be null, '{AUTO}' or a file path, got {value!r}"
        )
    if value == AUTO:
        sidecar = None if map_file is None else map_file.with_suffix(SIDECAR_SUFFIX)
        return sidecar if sidecar is not None and sidecar.is_file() else None
    path = Path(value).expanduser()
    if not path.is_file():
        raise MapError(f"config 'map': field 'routes' = {value!r}: no such file ({path.resolve()})")
    return path


def load_routes(path: str | Path) -> FixedRoutes:
    """The routes of a sidecar file (see the module); ``MapError`` naming the file and the field
    (``routes[k].start.yaw`` ...) on anything missing, non-numeric, non-finite or out of range."""
    path = Path(path)
    try:
        text = path.read_text()
        data = yaml.safe_load(text) if path.suffix in (".yaml", ".yml") else json.loads(text)
    except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError) as err:
        raise MapError(f"{path}: not a readable routes file: {err}") from err
    if isinstance(data, Mapping) and "routes" in data:
        both = sorted({"start", "goal"} & set(data))
        if both:
            raise MapError(
                f"{path}: holds both a 'routes' list and a route of its own ({both}): keep one form"
            )
        entries, prefix = data["routes"], "routes"
        if not isinstance(entries, list) or not entries:
            raise MapError(f"{path}: field 'routes' must be a non-empty list of routes")
        names = [f"{prefix}[{k}]." for k in range(len(entries))]
    else:
        entries, names = [data], [""]
    rows = [_route(path, entry, name) for entry, name in zip(entries, names, strict=True)]
    columns = torch.tensor(rows, dtype=torch.float32)  # [R, 8]
    return FixedRoutes(
        start=columns[:, 0:2].contiguous(),
        yaw=columns[:, 2].contiguous(),
        goal=columns[:, 3:5].contiguous(),
        goal_tolerance=columns[:, 5].contiguous(),
        time_limit_s=columns[:, 6].contiguous(),
        optimal_time_s=columns[:, 7].contiguous(),
        source=str(path),
    )


def _route(path: Path, entry: Any, name: str) -> list[float]:
    """``[x, y, yaw, goal_x, goal_y, tolerance, time_limit, optimal_time]`` of one route."""
    if not isinstance(entry, Mapping):
        raise MapError(f"{path}: {name or 'the file'} must be a route mapping, got {entry!r}")
    start, goal = _mapping(path, entry, name, "start"), _mapping(path, entry, name, "goal")
    yaw = _number(path, start, f"{name}start", "yaw")
    if abs(yaw) > 2 * math.pi:
        raise MapError(
            f"{path}: field '{name}start.yaw' = {yaw!r} is beyond ±2π: the yaw is in radians"
        )
    values = [
        _number(path, start, f"{name}start", "x"),
        _number(path, start, f"{name}start", "y"),
        yaw,
        _number(path, goal, f"{name}goal", "x"),
        _number(path, goal, f"{name}goal", "y"),
        _number(path, entry, name.rstrip("."), "goal_tolerance_m", positive=True),
        _number(path, entry, name.rstrip("."), "time_limit_s", positive=True),
    ]
    optimal = math.nan
    if entry.get("barn_optimal_time_s") is not None:
        optimal = _number(path, entry, name.rstrip("."), "barn_optimal_time_s", positive=True)
        if values[6] < optimal:
            raise MapError(
                f"{path}: field '{name}time_limit_s' = {values[6]:g} s is shorter than its "
                f"barn_optimal_time_s {optimal:g} s: no run can arrive in time"
            )
    return [*values, optimal]


def _mapping(path: Path, entry: Mapping, name: str, key: str) -> Mapping:
    value = entry.get(key)
    if not isinstance(value, Mapping):
        problem = "is missing" if value is None else f"must be a mapping, got {value!r}"
        raise MapError(f"{path}: field '{name}{key}' {problem}")
    return value


def _number(path: Path, data: Mapping, where: str, key: str, positive: bool = False) -> float:
    """The finite (and, with ``positive``, > 0) number ``data[key]``; the field is named
    ``where.key`` in the error."""
    field = f"{where}.{key}" if where else key
    if key not in data or data[key] is None:
        raise MapError(f"{path}: field '{field}' is missing")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{path}: field '{field}' must be a number, got {value!r}")
    if not math.isfinite(value):
        raise MapError(f"{path}: field '{field}' must be finite, got {value!r}")
    if positive and not value > 0:
        raise MapError(f"{path}: field '{field}' must be > 0, got {value!r}")
    return float(value)
