"""Parameter sets of the tuned navigation stack: the RL action is an index into them.

Each set has the 8 DWA / cost-map parameters of ``PARAM_NAMES`` (the paper's appendix order).
Sets are written once, in a YAML file with a list of mappings (the library ``conf/param_sets.yaml``
or any user file)::

    sets:
      - {name: "0", max_vel_x: 1.59, max_vel_theta: 0.89, vx_samples: 12, vtheta_samples: 18,
         occdist_scale: 0.40, path_distance_bias: 16, goal_distance_bias: 7, inflation_radius: 0.42}

or of 8-element lists in that order. They are validated with errors naming the file, set and field.
The options of the ``params`` group (``conf/params/<name>.yaml``) select sets by name::

    file: null                      # null: the library; else a YAML file of sets
    select: ["0", "1", "2", "3"]    # names, in action order (null: every set of the file)

and :func:`parameter_sets_from_config` is the one place where such a selection (or an option's
name) becomes the ``[N, 8]`` table.
"""

from __future__ import annotations

import math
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
# The DWA scores every (vx, vtheta) sample of every env at every rollout point: [B, samples,
# points] tensors, ~25 MB each at 64 envs and 10,000 samples. A guard against typos (a 100,000 ×
# 100,000 grid asked for 40 GB), far above ROS's default 3 × 20 and APPLR's largest 12 × 40.
MAX_SAMPLES = 10_000
_FLOAT32_MAX = float(torch.finfo(torch.float32).max)
# The repository's conf/ (not via ptdrl.config, a module of the same layer).
_CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
LIBRARY = _CONF_DIR / "param_sets.yaml"  # every shipped set, once, by name
GROUP_DIR = _CONF_DIR / "params"  # the options of the params group: selections by name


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


ParamsConfig = Mapping[str, Any] | str


def parameter_sets_from_config(cfg: ParamsConfig, base_dir: str | Path = ".") -> ParameterSets:
    """The validated sets that a ``params`` config names, in its order. ``cfg`` is

    - a string: the option ``conf/params/<cfg>.yaml`` of the group (``ptdrl8``, ``all``, ...);
    - ``{file: null, select: [names]}``: those sets of the library :data:`LIBRARY`;
    - ``{file: path, select: null | [names]}``: every set of that YAML file (a relative path is
      relative to ``base_dir``), or those named;
    - ``{sets: [...]}`` (the inline form, :func:`inline_parameter_config`): those sets.

    A name that is not in the file is an error naming it and the file."""
    return _resolve(cfg, base_dir)[1]


def inline_parameter_config(
    cfgs: ParamsConfig | Sequence[ParamsConfig], base_dir: str | Path = "."
) -> dict[str, Any]:
    """The inline form ``{"file": None, "sets": [...]}`` of the sets of one ``params`` config (see
    :func:`parameter_sets_from_config`), or of several, concatenated in order without repeats:
    a set named like an earlier one must have its values (else an error naming both files). The
    entries are the mappings as written in their files, so the form keys a config by value."""
    items = [cfgs] if isinstance(cfgs, str | Mapping) else list(cfgs)
    entries: list[dict[str, Any]] = []
    rows: dict[str, tuple[torch.Tensor, str]] = {}
    for item in items:
        selected, sets = _resolve(item, base_dir)
        for entry, name, row in zip(selected, sets.names, sets.table, strict=True):
            if name not in rows:
                rows[name] = (row, sets.source)
                entries.append(entry)
            elif not torch.equal(rows[name][0], row):
                raise ParameterSetError(
                    f"set '{name}' of {sets.source} differs from the set '{name}' of "
                    f"{rows[name][1]}; one table cannot hold both: rename one of them"
                )
    return {"file": None, "sets": entries}


def group_option(name: str) -> dict[str, Any]:
    """The option ``conf/params/<name>.yaml`` of the params group (a selection, see the module)."""
    path = GROUP_DIR / f"{name}.yaml"
    options = sorted(p.stem for p in GROUP_DIR.glob("*.yaml"))
    if not path.is_file():
        raise ParameterSetError(f"{path}: no params option {name!r} (options: {options})")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, Mapping):
        raise ParameterSetError(f"{path}: expected a mapping with 'file' and 'select'")
    return dict(data)


def _resolve(cfg: ParamsConfig, base_dir: str | Path) -> tuple[list[dict], ParameterSets]:
    """The selected entries (mappings with ``name``) of ``cfg`` and their :class:`ParameterSets`."""
    where = "config 'params'"
    if isinstance(cfg, str):
        where, cfg = f"{GROUP_DIR / cfg}.yaml", group_option(cfg)
    if not isinstance(cfg, Mapping):
        raise ParameterSetError(f"{where}: expected a mapping (file, select) or an option name")
    unknown = sorted(set(cfg) - {"file", "select", "sets"})
    if unknown:
        raise ParameterSetError(f"{where}: unknown keys {unknown} (keys: file, select, sets)")
    file, select, inline = cfg.get("file"), cfg.get("select"), cfg.get("sets")
    if file == "???":
        raise ParameterSetError(
            f"{where}: 'file' is not set: give params.file=<a YAML file with a 'sets' list>"
        )
    if file and inline is not None:
        raise ParameterSetError(f"{where}: give either 'file' or inline 'sets', not both")
    if file:
        path = Path(str(file))
        path = path if path.is_absolute() else Path(base_dir) / path
        entries, source = _read_sets(path), str(path)
    elif inline is not None:
        entries, source = inline, where
    else:
        entries, source = _read_sets(LIBRARY), str(LIBRARY)
    every = parse_parameter_sets(entries, source)  # validates every set of the source
    if select is None:
        indices = list(range(len(every)))
    else:
        if isinstance(select, str) or not isinstance(select, Sequence) or not select:
            raise ParameterSetError(
                f"{where}: 'select' must be a non-empty list of set names, got {select!r}"
            )
        names = [str(n) for n in select]
        missing = [n for n in names if n not in every.names]
        if missing:
            raise ParameterSetError(
                f"{where}: 'select' names sets {missing} that {source} does not have "
                f"(its sets: {list(every.names)})"
            )
        if len(set(names)) != len(names):
            raise ParameterSetError(f"{where}: 'select' names a set twice: {names}")
        indices = [every.names.index(n) for n in names]
    selected = [_as_mapping(entries[i], every.names[i]) for i in indices]
    return selected, every.subset(indices)


def _as_mapping(entry: Any, name: str) -> dict[str, Any]:
    """A validated entry as a mapping with its ``name`` (8-element lists get their index's)."""
    if isinstance(entry, Mapping):
        return dict(entry) if "name" in entry else {"name": name, **entry}
    return {"name": name, **dict(zip(PARAM_NAMES, entry, strict=True))}


def load_parameter_sets(path: str | Path) -> ParameterSets:
    """Read and validate a YAML file of parameter sets."""
    return parse_parameter_sets(_read_sets(Path(path)), source=str(path))


def _read_sets(path: Path) -> Any:
    """The ``sets`` list of a YAML file (or the file's top-level list), unvalidated."""
    if not path.is_file():
        raise ParameterSetError(f"{path}: parameter-set file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ParameterSetError(f"{path}: not a readable YAML file ({err})") from err
    return data.get("sets") if isinstance(data, Mapping) else data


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
        name = entry.get("name", i)
        if isinstance(name, bool) or not isinstance(name, str | int) or str(name) == "":
            raise ParameterSetError(
                f"{where}: field 'name' must be a non-empty string (or an integer), got {name!r}"
            )
        name = str(name)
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
        if not math.isfinite(value) or abs(value) > _FLOAT32_MAX:
            raise ParameterSetError(
                f"{where}: field '{field_name}' must be a finite number (float32), got {value}"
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
    samples = values[VX_SAMPLES] * values[VTHETA_SAMPLES]
    if samples > MAX_SAMPLES:
        raise ParameterSetError(
            f"{where}: vx_samples x vtheta_samples = {samples:.0f} velocity samples, more than "
            f"{MAX_SAMPLES:,} (the DWA scores each of them at every rollout point of every env)"
        )
    return name, values


@dataclass(frozen=True)
class ParamRanges:
    """Continuous DWA parameters (an APPLR-style action, Xu et al. 2021): each field of
    ``PARAM_NAMES`` takes any value in ``[low, high]`` (``[8]`` float32 each); the sample counts
    are rounded to integers when the values are applied (:meth:`apply`)."""

    low: torch.Tensor
    high: torch.Tensor
    source: str = "<config>"

    def to(self, device: torch.device | str) -> ParamRanges:
        return ParamRanges(self.low.to(device), self.high.to(device), self.source)

    def as_dict(self) -> dict[str, list[float]]:
        """``{field: [low, high]}``, the form :func:`param_ranges_from_config` reads."""
        return {
            name: [float(lo), float(hi)]
            for name, lo, hi in zip(PARAM_NAMES, self.low.tolist(), self.high.tolist(), strict=True)
        }

    def apply(self, values: torch.Tensor, tolerance: float = 1e-4) -> torch.Tensor:
        """``values [B, 8]`` (float, columns ``PARAM_NAMES``) checked and made usable: finite and
        inside ``[low, high]`` up to ``tolerance`` of the field's width (float rounding of a
        rescaled action; clamped in), else a ``ValueError`` naming the field and the value; the
        sample counts rounded to the nearest integer."""
        if values.ndim != 2 or values.shape[-1] != len(PARAM_NAMES):
            raise ValueError(
                f"continuous parameters must be [B, {len(PARAM_NAMES)}] (columns "
                f"{list(PARAM_NAMES)}), got shape {tuple(values.shape)}"
            )
        if not values.dtype.is_floating_point:
            raise ValueError(f"continuous parameters must be floats, got {values.dtype}")
        slack = tolerance * (self.high - self.low)
        bad = ~torch.isfinite(values) | (values < self.low - slack) | (values > self.high + slack)
        if bool(bad.any()):
            env, col = (int(i) for i in bad.nonzero()[0])
            raise ValueError(
                f"continuous parameter '{PARAM_NAMES[col]}' = {float(values[env, col]):.6g} (env "
                f"{env}) is outside its range [{float(self.low[col]):.6g}, "
                f"{float(self.high[col]):.6g}] ({self.source})"
            )
        out = torch.minimum(torch.maximum(values.float(), self.low), self.high)
        counts = [VX_SAMPLES, VTHETA_SAMPLES]
        out[:, counts] = out[:, counts].round()
        return out


def param_ranges_from_config(cfg: Mapping[str, Any], source: str = "config") -> ParamRanges:
    """:class:`ParamRanges` from ``{field: [low, high]}`` with every field of ``PARAM_NAMES``
    (errors name ``source``, the field and the value): ``low < high``, finite, the sample counts
    integers >= 1, the velocity limits positive, everything >= 0."""
    if not isinstance(cfg, Mapping):
        raise ParameterSetError(f"{source}: expected a mapping {{field: [low, high]}}, got {cfg!r}")
    unknown = sorted(set(cfg) - set(PARAM_NAMES))
    missing = [p for p in PARAM_NAMES if p not in cfg]
    if unknown or missing:
        raise ParameterSetError(
            f"{source}: wrong fields (unknown {unknown}, missing {missing}); the ranges have "
            f"exactly the 8 fields {list(PARAM_NAMES)}"
        )
    lows, highs = [], []
    for name in PARAM_NAMES:
        pair = cfg[name]
        where = f"{source}: field '{name}'"
        if isinstance(pair, str) or not isinstance(pair, Sequence) or len(pair) != 2:
            raise ParameterSetError(f"{where} must be [low, high], got {pair!r}")
        for value in pair:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterSetError(f"{where}: bounds must be numbers, got {pair!r}")
            if not math.isfinite(value) or value < 0:
                raise ParameterSetError(f"{where}: bounds must be finite and >= 0, got {pair!r}")
        lo, hi = float(pair[0]), float(pair[1])
        if not lo < hi:
            raise ParameterSetError(f"{where}: need low < high, got {pair!r}")
        if name in _INTEGER and (lo != int(lo) or hi != int(hi) or lo < 1):
            raise ParameterSetError(
                f"{where}: sample counts need integer bounds >= 1, got {pair!r}"
            )
        if name in _POSITIVE and lo <= 0:
            raise ParameterSetError(f"{where}: the velocity limit must be positive, got {pair!r}")
        lows.append(lo)
        highs.append(hi)
    return ParamRanges(
        torch.tensor(lows, dtype=torch.float32), torch.tensor(highs, dtype=torch.float32), source
    )
