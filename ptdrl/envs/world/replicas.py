"""Replicated batches: ``R`` copies of one batch of ``B0`` envs, stepped as one batch of
``B0 * R`` (env ``k * B0 + i`` is env ``i`` of copy ``k``).

Every random draw of a world is made for its whole batch at once, with shapes that do not depend
on its state (``Crowd._replan``, ``World.new_goals``): env ``i`` of a batch of ``B0`` draws the
same numbers whatever its neighbours do. So ``R`` policies evaluated on the same seeded routes
draw identical random numbers, and a batch of their ``R`` copies reproduces each of them if it
draws for ``B0`` envs and repeats the draw ``R`` times (up to the last bits of a few lidar
ranges, which depend on the batch's other rays: see :mod:`ptdrl.evaluation.batched`). That is
what the helpers here do; an evaluation then rolls out several methods in one batched rollout
(:mod:`ptdrl.evaluation.batched`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch


def replica_rows(batch_size: int, replicas: int) -> int:
    """The envs of one copy, ``batch_size / replicas`` (an error unless it divides evenly)."""
    if replicas < 1 or batch_size % replicas:
        raise ValueError(
            f"a batch of {batch_size} envs cannot hold {replicas} equal replicas "
            "(replicas must be >= 1 and divide the batch size)"
        )
    return batch_size // replicas


def tile(x: torch.Tensor, replicas: int) -> torch.Tensor:
    """``x [B0, ...]`` repeated ``replicas`` times along dim 0: ``[B0 * replicas, ...]``."""
    return x if replicas == 1 else x.repeat(replicas, *([1] * (x.ndim - 1)))


def draw_replicated(
    draw: Callable[[tuple[int, ...]], torch.Tensor], shape: Sequence[int], replicas: int
) -> torch.Tensor:
    """``draw(shape)`` for a replicated batch (``shape[0]`` envs): ``draw`` for one copy's rows
    (``shape[0] / replicas``), tiled ``replicas`` times, so that every copy gets the numbers a
    batch of its own would draw."""
    shape = tuple(int(s) for s in shape)
    if replicas == 1:
        return draw(shape)
    rows = replica_rows(shape[0], replicas)
    return tile(draw((rows, *shape[1:])), replicas)
