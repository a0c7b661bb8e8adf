"""APPLD's labelled lidar scans: NavEnv driven with random parameter switching, one row per
control step with the scan and the simulator's ground-truth context
(:mod:`ptdrl.envs.contexts`); the context classifier trains on them
(:mod:`ptdrl.training.context_classifier`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tqdm import tqdm

from ptdrl import threads
from ptdrl.collectors.dataset import make_collector
from ptdrl.envs.factory import make_nav_env
from ptdrl.policies.random_switch import RandomSwitchPolicy


def collect_context_data(
    nav_cfg: Mapping[str, Any],
    total_frames: int,
    batch_size: int,
    seed: int,
    min_hold: int,
    max_hold: int,
    progress: bool = True,
    frames_per_batch: int | None = None,
) -> TensorDict:
    """``total_frames`` labelled scans from ``batch_size`` NavEnvs (``nav_cfg``: a resolved
    ``conf/nav.yaml``) under :class:`RandomSwitchPolicy` (sets held ``U{min_hold..max_hold}``
    steps), collected by a TorchRL ``Collector`` (envs auto-reset).

    Returns a TensorDict ``[N]``: ``scan [N, beams]`` float32 (m), ``context [N]`` int64
    (``CONTEXTS`` index), ``episode [N]`` int64 (unique per episode, the collector's
    trajectory id) and ``step [N]`` int64 (index in the episode); all at the same control step.
    Rows are in collector order (per batch: env-major, then time)."""
    if total_frames < 1 or batch_size < 1:
        raise ValueError(
            f"collect_context_data: need total_frames >= 1 and batch_size >= 1, got "
            f"{total_frames}, {batch_size}"
        )
    env = make_nav_env(nav_cfg, batch_size=batch_size, seed=seed)
    policy = RandomSwitchPolicy(len(env.param_sets), batch_size, min_hold, max_hold, seed)
    steps = math.ceil(total_frames / batch_size)  # per env
    if frames_per_batch is None:
        frames_per_batch = batch_size * min(steps, 200)
    collector = make_collector(env, policy, frames_per_batch)
    parts: list[TensorDict] = []
    rows = 0
    bar = tqdm(total=total_frames, desc="collecting", unit="step", disable=not progress)
    try:
        for batch in collector:
            threads.tick()
            flat = batch.reshape(-1)
            part = TensorDict(
                {
                    "scan": flat.get("scan").float(),
                    "context": flat.get("context").reshape(-1).long(),
                    "episode": flat.get(("collector", "traj_ids")).reshape(-1).long(),
                    "step": flat.get("episode_step").reshape(-1).long(),
                },
                batch_size=flat.batch_size,
            ).cpu()
            n = min(part.shape[0], total_frames - rows)
            parts.append(part[:n])
            rows += n
            bar.update(n)
            if rows >= total_frames:
                break
    finally:
        bar.close()
        collector.shutdown()
    return torch.cat(parts)


def check_context_data(data: TensorDictBase, num_contexts: int) -> tuple[torch.Tensor, ...]:
    """``(scan [N, beams] float, context [N] long, episode [N] long)`` of ``data``; errors name
    the field."""
    for key in ("scan", "context", "episode"):
        if key not in data.keys():
            raise ValueError(
                f"context data: no field '{key}' (has {sorted(data.keys())}); see collect_context_data"
            )
    scan, context, episode = data.get("scan"), data.get("context"), data.get("episode")
    n = scan.shape[0] if scan.dim() else 0
    if scan.dim() != 2 or n == 0:
        raise ValueError(f"context data: field 'scan' must be [N, beams], got {list(scan.shape)}")
    if context.numel() != n or context.dtype.is_floating_point:
        raise ValueError(
            f"context data: field 'context' must be integer [N] (N = {n}), got "
            f"{context.dtype} {list(context.shape)}"
        )
    if episode.numel() != n or episode.dtype.is_floating_point:
        raise ValueError(
            f"context data: field 'episode' must be integer [N] (N = {n}), got "
            f"{episode.dtype} {list(episode.shape)}"
        )
    context = context.reshape(-1).long()
    lo, hi = int(context.min()), int(context.max())
    if lo < 0 or hi >= num_contexts:
        raise ValueError(
            f"context data: field 'context' must lie in 0..{num_contexts - 1}, got {lo}..{hi}"
        )
    return scan.float(), context, episode.reshape(-1).long()
