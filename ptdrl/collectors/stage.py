"""Stage 1 wired up: NavEnv + random parameter switching -> the world-model dataset on disk."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tensordict import TensorDictBase

from ptdrl.collectors.dataset import collect_dataset
from ptdrl.collectors.random_switch import RandomSwitchPolicy
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.build import load_map, plan_fields


def run_collect(
    nav_cfg: Mapping[str, Any],
    collect_cfg: Mapping[str, Any],
    output: str | Path,
    progress: bool = True,
) -> TensorDictBase:
    """Collect ``collect_cfg['total_frames']`` steps (``batch_size`` envs, ``frames_per_batch``,
    sets held ``U{min_hold..max_hold}`` steps, ``seed``) into ``output``; resumes a killed run."""
    c = collect_cfg
    occ = load_map(nav_cfg["map"])
    fields = plan_fields(occ, nav_cfg["map"], nav_cfg["robot"]["radius"])

    def make_env(seed: int):
        return make_nav_env(
            nav_cfg, batch_size=int(c["batch_size"]), seed=seed, occ_map=occ, fields=fields
        )

    def make_policy(env, seed: int):
        return RandomSwitchPolicy(
            len(env.param_sets), env.batch_size[0], int(c["min_hold"]), int(c["max_hold"]), seed
        )

    return collect_dataset(
        make_env,
        make_policy,
        output,
        int(c["total_frames"]),
        int(c["frames_per_batch"]),
        int(c["seed"]),
        progress=progress,
    )
