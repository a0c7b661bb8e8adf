"""Stage collect: NavEnv + random parameter switching -> the world-model dataset on disk
(``<out_dir>/dataset``, a memory-mapped TensorDict; a killed run resumes)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptdrl.collectors.dataset import collect_dataset
from ptdrl.config import bind
from ptdrl.envs.factory import check_nav_config, make_nav_env
from ptdrl.envs.world.build import load_map, load_map_pool, plan_fields
from ptdrl.envs.world.pool import pool_maps_driven
from ptdrl.params import inline_parameter_config
from ptdrl.policies.random_switch import RandomSwitchPolicy
from ptdrl.stages import WORLD_GROUPS
from ptdrl.threads import use_threads
from ptdrl.training.loop import run_identity

NAME = "collect"
INPUTS: tuple[str, ...] = ()
DATASET = "dataset"  # the dataset's folder inside the stage folder


@dataclass(frozen=True)
class CollectConfig:
    """The ``collect`` section (``conf/stage/collect.yaml``)."""

    total_frames: int  # control steps to collect, over all envs
    batch_size: int  # parallel envs
    frames_per_batch: int  # rows written per collector batch
    min_hold: int  # a random set is held U{min_hold..max_hold} steps
    max_hold: int
    seed: int
    num_threads: int  # torch intra-op threads (with follow_load: at most)
    follow_load: bool  # fewer threads while other processes keep cores busy (ptdrl/threads.py)

    def __post_init__(self) -> None:
        positive = ("total_frames", "batch_size", "frames_per_batch", "min_hold", "num_threads")
        bad = [k for k in positive if getattr(self, k) < 1]
        if bad or self.max_hold < self.min_hold:
            raise ValueError(
                f"config 'collect': {bad or ['max_hold']} must be >= 1 (max_hold >= min_hold), "
                f"got {self}"
            )


def check(cfg: Mapping[str, Any]) -> CollectConfig:
    """The bound ``collect`` section (errors name the key), before anything runs."""
    check_nav_config(cfg)
    return bind(CollectConfig, cfg[NAME], NAME)


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Collect ``collect.total_frames`` steps (``batch_size`` envs, ``frames_per_batch``, sets
    held ``U{min_hold..max_hold}`` steps, ``seed``; the maps of ``map.pool`` in turn if it is
    set) into ``out_dir/dataset``; returns the row and episode counts."""
    c = check(cfg)
    use_threads(c.num_threads, c.follow_load, NAME)
    # map.pool: the maps in turn (those that total_frames drives: at most one collector batch
    # past it, in steps of the batch)
    batch_steps = (c.total_frames + c.frames_per_batch) // c.batch_size + 1
    max_maps = pool_maps_driven(cfg["map"], batch_steps)
    pool = load_map_pool(cfg["map"], cfg["robot"]["radius"], bool(cfg["progress"]), max_maps)
    occ = None if pool else load_map(cfg["map"])
    fields = None if pool else plan_fields(occ, cfg["map"], cfg["robot"]["radius"])

    def make_env(seed: int):
        return make_nav_env(
            cfg, batch_size=c.batch_size, seed=seed, occ_map=occ, fields=fields, pool=pool
        )

    def make_policy(env, seed: int):
        return RandomSwitchPolicy(
            len(env.param_sets), env.batch_size[0], c.min_hold, c.max_hold, seed
        )

    data = collect_dataset(
        make_env,
        make_policy,
        Path(out_dir) / DATASET,
        c.total_frames,
        c.frames_per_batch,
        c.seed,
        progress=bool(cfg["progress"]),
        identity=dataset_identity(cfg),
    )
    return {"rows": int(data.shape[0]), "episodes": int(data["episode"].unique().numel())}


def _without_nulls(value: Any) -> Any:
    """Nested mappings without their null values (a key added later with a null default, that
    is with what the code did before it, keeps an identity)."""
    if isinstance(value, Mapping):
        return {k: _without_nulls(v) for k, v in value.items() if v is not None}
    return value


def dataset_identity(cfg: Mapping[str, Any]) -> str:
    """What the collected rows depend on, as a key (:func:`~ptdrl.training.loop.run_identity`):
    the ``collect`` section but its speed keys, and the world's groups with the parameter sets
    inline. ``collect_dataset`` refuses a folder that holds rows of another one."""
    world = {g: cfg[g] for g in WORLD_GROUPS} | {"params": inline_parameter_config(cfg["params"])}
    section = {k: v for k, v in cfg[NAME].items() if k not in ("num_threads", "follow_load")}
    return run_identity(_without_nulls({"world": world, NAME: section}))
