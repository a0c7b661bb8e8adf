"""Parameter sets of the tuned navigation stack: the RL action is an index into them.

Each set has the 8 DWA / cost-map parameters of ``PARAM_NAMES`` (the paper's appendix order).
Sets are given in YAML (``conf/params/*.yaml`` or any user file) as a list of mappings::

    sets:
      - {name: "0", max_vel_x: 1.59, max_vel_theta: 0.89, vx_samples: 12, vtheta_samples: 18,
         occdist_scale: 0.40, path_distance_bias: 16, goal_distance_bias: 7, inflation_radius: 0.42}

or of 8-element lists in that order. They are validated with errors naming the file, set and field.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml

PARAM_NAMES = (
    "max_vel_x",  # m/s
    "max_vel_theta",  # rad/s
    "vx_samples",  # integer >= 1
    "vtheta_samples",  # integer >= 1
    "occdist_scale",
    "path_distance_bias",
    "goal_distance_bias",
    "inflation_radius",  # m
)
MAX_VEL_X, MAX_VEL_THETA, VX_SAMPLES, VTHETA_SAMPLES = 0, 1, 2, 3
OCCDIST_SCALE, PATH_DISTANCE_BIAS, GOAL_DISTANCE_BIAS, INFLATION_RADIUS = 4, 5, 6, 7
_INTEGER = {"vx_samples", "vtheta_samples"}
_POSITIVE = {"max_vel_x", "max_vel_theta"}


class ParameterSetError(ValueError):
    """An invalid parameter set; the message names the source, the set and the field."""


@dataclass(frozen=True)
class ParameterSets:
    """``N`` parameter sets: ``names`` and ``table [N, 8]`` float32 (columns ``PARAM_NAMES``)."""

    names: tuple[str, ...]
    table: torch.Tensor
    source: str = "<config>"

    def __len__(self) -> int:
        return len(self.names)

    def to(self, device: torch.device | str) -> ParameterSets:
        return ParameterSets(self.names, self.table.to(device), self.source)

    def column(self, name: str) -> torch.Tensor:
        """``[N]`` values of one parameter."""
        return self.table[:, PARAM_NAMES.index(name)]

    def subset(self, indices: Sequence[int]) -> ParameterSets:
        """The sets at ``indices``, in that order."""
        idx = list(indices)
        return ParameterSets(tuple(self.names[i] for i in idx), self.table[idx], self.source)


def parameter_sets_from_config(cfg: Mapping[str, Any], base_dir: str | Path = ".") -> ParameterSets:
    """From a ``conf/params`` entry: inline ``sets``, or ``file`` (a YAML with ``sets``)."""
    if cfg.get("file"):
        path = Path(str(cfg["file"]))
        return load_parameter_sets(path if path.is_absolute() else Path(base_dir) / path)
    return parse_parameter_sets(cfg.get("sets"), source="config 'params'")


def load_parameter_sets(path: str | Path) -> ParameterSets:
    """Read and validate a YAML file of parameter sets."""
    path = Path(path)
    if not path.is_file():
        raise ParameterSetError(f"{path}: parameter-set file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ParameterSetError(f"{path}: not valid YAML ({err})") from err
    sets = data.get("sets") if isinstance(data, Mapping) else data
    return parse_parameter_sets(sets, source=str(path))


def parse_parameter_sets(sets: Any, source: str = "<config>") -> ParameterSets:
    """Validate a list of sets (mappings or 8-element lists) into :class:`ParameterSets`."""
    if not isinstance(sets, Sequence) or isinstance(sets, str) or len(sets) == 0:
        raise ParameterSetError(
            f"{source}: field 'sets' must be a non-empty list of parameter sets"
        )
    names, rows = [], []
    for i, entry in enumerate(sets):
        name, values = _parse_entry(entry, i, source)
        names.append(name)
        rows.append(values)
    if len(set(names)) != len(names):
        raise ParameterSetError(f"{source}: set names must be unique, got {names}")
    return ParameterSets(tuple(names), torch.tensor(rows, dtype=torch.float32), source)


def _parse_entry(entry: Any, i: int, source: str) -> tuple[str, list[float]]:
    where = f"{source}: set {i}"
    if isinstance(entry, Mapping):
        name = str(entry.get("name", i))
        where = f"{source}: set '{name}'"
        fields = {k: v for k, v in entry.items() if k != "name"}
        unknown = sorted(set(fields) - set(PARAM_NAMES))
        missing = [p for p in PARAM_NAMES if p not in fields]
        if unknown or missing:
            raise ParameterSetError(
                f"{where}: wrong fields (unknown {unknown}, missing {missing}); "
                f"a set has exactly the 8 fields {list(PARAM_NAMES)}"
            )
        raw = [fields[p] for p in PARAM_NAMES]
    elif isinstance(entry, Sequence) and not isinstance(entry, str):
        name = str(i)
        if len(entry) != len(PARAM_NAMES):
            raise ParameterSetError(
                f"{where}: wrong arity: {len(entry)} values, expected {len(PARAM_NAMES)} "
                f"in the order {list(PARAM_NAMES)}"
            )
        raw = list(entry)
    else:
        raise ParameterSetError(f"{where}: must be a mapping or a list of 8 numbers, got {entry!r}")
    values = []
    for field_name, value in zip(PARAM_NAMES, raw, strict=True):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterSetError(
                f"{where}: field '{field_name}' must be a number, got {value!r}"
            )
        if field_name in _INTEGER and (float(value) != int(value) or value < 1):
            raise ParameterSetError(
                f"{where}: field '{field_name}' must be an integer >= 1, got {value}"
            )
        if field_name in _POSITIVE and value <= 0:
            raise ParameterSetError(f"{where}: field '{field_name}' must be positive, got {value}")
        if value < 0:
            raise ParameterSetError(f"{where}: field '{field_name}' must be >= 0, got {value}")
        values.append(float(value))
    return name, values
