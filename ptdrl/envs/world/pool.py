"""Several maps to train on in turn (``map.pool``): the generalisation ablation (1, 4, 16
procedural buildings) and BARN's training worlds.

``map.pool`` is null (one map) or a mapping::

    every: 2000          # batch steps on one map; then every episode in flight is truncated and
                         # all envs move on to the next map of the list (back to the first after
                         # the last). Or "spread": all maps at once, env i of the batch on map
                         # i mod N (ptdrl.envs.world.spread; sampled routes, one resolution)
    maps: [{seed: 1}, {seed: 2}]   # overrides of the map group, one map each ...
    glob: null           # ... or map_server YAMLs matched by this glob (kind ros), in natural
                         # order (world_2 before world_10), of which file i is kept when
    split: null          # i mod split.modulo is in split.keep ({modulo: 5, keep: [1, 2, 3, 4]})

Each pool map is the map group with its pool removed and the override applied, so it keeps
every other key (resolution, routes: auto, outside_is, ...). Only the training envs drive the
pool (the collect and DDQN stages, :func:`ptdrl.envs.factory.make_nav_env`'s ``pool``); the
evaluation, the greedy curve and the baselines drive the map group itself.
"""

from __future__ import annotations

import glob as globbing
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ptdrl.envs.world.maps import MapError

LIST_KEYS = ("maps", "glob", "split")  # a list of maps (map.pool, evaluate.maps)
POOL_KEYS = ("every", *LIST_KEYS)


def _natural_key(path: str) -> list[Any]:
    """Sort key that orders the numbers in a name by value (``world_2`` before ``world_10``)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path)]


SPREAD = "spread"  # map.pool.every: every map at once, env i on map i mod N


def pool_is_spread(map_cfg: Mapping[str, Any]) -> bool:
    """Whether ``map.pool`` spreads the batch over its maps (``every: spread``)."""
    pool = map_cfg.get("pool")
    return isinstance(pool, Mapping) and pool.get("every") == SPREAD


def pool_rotation_steps(map_cfg: Mapping[str, Any]) -> int:
    """``map.pool.every`` (batch steps per map), 0 without a pool or with ``every: spread``."""
    pool = map_cfg.get("pool")
    return 0 if not pool or pool_is_spread(map_cfg) else int(pool["every"])


def pool_maps_driven(map_cfg: Mapping[str, Any], batch_steps: int) -> int | None:
    """How many maps of ``map.pool`` a run of at most ``batch_steps`` steps of its batch can
    drive (the rotation moves on every ``map.pool.every`` steps; one map more, for the reset after
    the last step), or None without a pool: what a stage needs to build. Every pool map held in
    memory costs ~20 MB at 64 envs (its goal fields and its world); BARN's 200 training worlds
    held 5-7 GB per DDQN job, of which it drove 13."""
    every = pool_rotation_steps(map_cfg)  # (0 with every: spread, which builds every map)
    return None if not every else int(batch_steps) // every + 2


def pool_map_configs(map_cfg: Mapping[str, Any], base_dir: str | Path = ".") -> list[dict]:
    """The map group of every pool map, in rotation order ([] without ``map.pool``), checked:
    a clear ``MapError`` naming ``map.pool`` and the key for a bad pool. ``base_dir``: where a
    relative glob is resolved (the launch directory)."""
    pool = map_cfg.get("pool")
    if pool is None:
        return []
    where = "config 'map.pool'"
    if not isinstance(pool, Mapping):
        raise MapError(f"{where}: expected a mapping with keys {POOL_KEYS}, got {pool!r}")
    unknown = sorted(set(pool) - set(POOL_KEYS))
    if unknown or "every" not in pool:
        raise MapError(f"{where}: unknown keys {unknown}; 'every' is required (keys {POOL_KEYS})")
    every = pool["every"]
    if every != SPREAD and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
        raise MapError(
            f"{where}: field 'every' must be an integer >= 1 batch step or {SPREAD!r}, "
            f"got {every!r}"
        )
    spec = {k: v for k, v in pool.items() if k != "every"}
    configs = map_list_configs(spec, map_cfg, where, base_dir)
    if every == SPREAD:
        _check_spread(configs, where)
    return configs


def _check_spread(configs: list[dict], where: str) -> None:
    """``every: spread`` lays the maps on one grid (one resolution each) and samples routes."""
    if len(configs) < 2:
        raise MapError(f"{where}: every: {SPREAD} needs >= 2 maps, got {len(configs)}")
    routed = [i for i, c in enumerate(configs) if c.get("routes") is not None]
    if routed:
        raise MapError(
            f"{where}: every: {SPREAD} drives sampled routes, but maps {routed} set 'routes' "
            f"(fixed routes): set map.routes=null, or drive the maps in turn (every: <steps>)"
        )
    for key in ("resolution", "planning_resolution"):
        values = sorted({c.get(key) for c in configs}, key=str)
        if len(values) > 1:
            raise MapError(
                f"{where}: every: {SPREAD} lays the maps on one grid and needs one '{key}', "
                f"got {values}"
            )


def evaluation_map_configs(
    map_cfg: Mapping[str, Any],
    spec: Mapping[str, Any] | None,
    base_dir: str | Path = ".",
    key: str = "evaluate.maps",
) -> list[dict]:
    """The map groups of ``evaluate.maps`` (or of the config ``key`` that lists maps the same
    way, e.g. ``baselines.maps``; ``spec``: ``maps``, or ``glob`` with an optional ``split``,
    as in ``map.pool``; ``None``: [], the map group alone), checked."""
    if spec is None:
        return []
    where = f"config '{key}'"
    if not isinstance(spec, Mapping) or set(spec) - set(LIST_KEYS):
        raise MapError(f"{where}: expected a mapping with keys among {LIST_KEYS}, got {spec!r}")
    return map_list_configs(spec, map_cfg, where, base_dir)


def map_list_configs(
    spec: Mapping[str, Any], map_cfg: Mapping[str, Any], where: str, base_dir: str | Path = "."
) -> list[dict]:
    """The map groups of a list ``spec`` (``maps``: overrides of ``map_cfg``; or ``glob`` with
    an optional ``split``), each ``map_cfg`` without its pool and with the override applied."""
    maps, pattern, split = spec.get("maps"), spec.get("glob"), spec.get("split")
    if (maps is None) == (pattern is None):
        raise MapError(f"{where}: give exactly one of 'maps' (overrides) and 'glob' (files)")
    base = {k: v for k, v in map_cfg.items() if k != "pool"}
    if maps is not None:
        if split is not None:
            raise MapError(f"{where}: field 'split' applies to 'glob' only")
        if not isinstance(maps, (list, tuple)) or not maps:
            raise MapError(f"{where}: field 'maps' must be a non-empty list, got {maps!r}")
        out = []
        for i, override in enumerate(maps):
            if not isinstance(override, Mapping):
                raise MapError(
                    f"{where}: maps[{i}] must be a mapping of map keys, got {override!r}"
                )
            bad = sorted(set(override) - set(base) | ({"pool"} & set(override)))
            if bad:
                raise MapError(f"{where}: maps[{i}] has keys that are not map keys: {bad}")
            out.append({**base, **dict(override)})
        return out
    files = _glob_files(str(pattern), Path(base_dir), where)
    if split is not None:
        files = _split(files, split, where)
    if not files:
        raise MapError(f"{where}: the split keeps none of the files of glob {pattern!r}")
    return [{**base, "kind": "ros", "path": path} for path in files]


def map_label(map_cfg: Mapping[str, Any]) -> str:
    """A short name of a map group: the map file's stem, or ``<kind> seed <seed>``."""
    if map_cfg.get("kind") == "ros" and map_cfg.get("path"):
        return Path(str(map_cfg["path"])).stem
    return f"{map_cfg.get('kind')} seed {map_cfg.get('seed')}"


def map_labels(configs: Sequence[Mapping[str, Any]]) -> list[str]:
    """:func:`map_label` of each map, made unique: `` seed <seed>`` added where one file is
    listed twice (goal places drawn with other seeds), then `` #<index>``."""
    labels = [map_label(c) for c in configs]
    if len(set(labels)) < len(labels):
        labels = [
            label if c.get("kind") != "ros" else f"{label} seed {c.get('seed')}"
            for label, c in zip(labels, configs, strict=True)
        ]
    if len(set(labels)) < len(labels):
        labels = [f"{label} #{i}" for i, label in enumerate(labels)]
    return labels


def _glob_files(pattern: str, base_dir: Path, where: str) -> list[str]:
    full = pattern if Path(pattern).is_absolute() else str(base_dir / pattern)
    files = sorted(globbing.glob(full), key=_natural_key)
    if not files:
        raise MapError(f"{where}: field 'glob' matches no file: {full!r}")
    return files


def _split(files: list[str], split: Any, where: str) -> list[str]:
    if not isinstance(split, Mapping) or set(split) != {"modulo", "keep"}:
        raise MapError(
            f"{where}: field 'split' must be {{modulo: int, keep: [ints]}}, got {split!r}"
        )
    modulo, keep = split["modulo"], split["keep"]
    if isinstance(modulo, bool) or not isinstance(modulo, int) or modulo < 1:
        raise MapError(f"{where}: split.modulo must be an integer >= 1, got {modulo!r}")
    ok = (
        isinstance(keep, (list, tuple))
        and keep
        and all(isinstance(k, int) and not isinstance(k, bool) and 0 <= k < modulo for k in keep)
    )
    if not ok:
        raise MapError(
            f"{where}: split.keep must be a non-empty list of residues in 0..{modulo - 1}, "
            f"got {keep!r}"
        )
    return [f for i, f in enumerate(files) if i % modulo in keep]  # file i: natural order
