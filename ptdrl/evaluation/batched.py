"""Several methods rolled out in one batch (issue 21, item 4): their paired episodes as the copies
of a replicated NavEnv (:mod:`ptdrl.envs.world.replicas`), each copy driven by one method.

Copy ``k`` (envs ``k * E`` to ``(k + 1) * E - 1``) starts from the routes and crowds of ``E``
envs of the evaluation's seed and draws their random numbers, so its episodes are those that
the method's own rollout of ``E`` envs would give: the world, the planner and the cost-map
compute each env's row on its own, whatever the batch's size (a test checks it), but for the
last bits of some lidar ranges. The lidar's exact cell traversal sizes its chunks by the rays
still in flight, and ~3 in 10,000 ranges of 70 envs differ by up to 5e-7 m when 420 other
envs are cast with them (``benchmarks/lidar_batch_dependence.py``). The cost-map's 5 cm cells
absorb that: the default evaluation's records were byte-identical both ways.

One step of ``R * E`` envs costs less than ``R`` steps of ``E`` envs (on 2 CPU threads, B = 490
steps ~2x the envs per second of B = 70 on one), but the batch steps until its longest episode
ends, and its finished envs still step in the world: on a 2-core CPU that ate the gain
(``docs/results/2026-12-25_batched_evaluation``). The methods' own networks (a world model, a
Q-network, the APPLD classifier) see only their copy's ``E`` rows, as in a rollout of their own.

TorchRL's ``TransformedEnv`` applies one transform stack to the whole batch; here only one
copy has a world model, so :class:`CopiesPolicy` runs each method's world-model transform on
its rows the way ``TransformedEnv`` would (``_reset`` after the reset, ``_step`` after each
step).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import Transform

from ptdrl.evaluation.rollout import START_KEYS, Policy


class CopiesPolicy(TensorDictModuleBase):
    """One policy per copy of a replicated batch: ``policies[k]`` acts on rows
    ``k * episodes .. (k + 1) * episodes - 1``, after ``world_models[k]`` (a frozen
    :class:`~ptdrl.modules.world_model.WorldModelTransform`, or None) added its state to them.
    Build one per rollout: its first call must follow the env's reset."""

    def __init__(
        self,
        policies: Sequence[Policy],
        world_models: Sequence[Transform | None],
        episodes: int,
    ) -> None:
        super().__init__()
        if len(policies) != len(world_models) or not policies:
            raise ValueError("CopiesPolicy: one world model (or None) per policy, at least one")
        self.policies, self.world_models = list(policies), list(world_models)
        self.episodes = int(episodes)
        self.in_keys, self.out_keys = [], ["action"]
        self._last: list[TensorDictBase | None] = [None] * len(policies)  # transformed rows

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        e, copies = self.episodes, len(self.policies)
        if tensordict.batch_size[0] != e * copies:
            raise ValueError(
                f"CopiesPolicy: a batch of {tensordict.batch_size[0]} envs, expected "
                f"{copies} copies of {e}"
            )
        actions = []
        for k, (policy, model) in enumerate(zip(self.policies, self.world_models, strict=True)):
            rows = tensordict[k * e : (k + 1) * e]
            if model is not None:  # (as TransformedEnv: the reset's rows, then each step's)
                last = self._last[k]
                rows = model._reset(None, rows) if last is None else model._step(last, rows)
                self._last[k] = rows
            actions.append(policy(rows).get("action"))
        return tensordict.set("action", torch.cat(actions))


def per_copy(
    fn: Callable[[torch.Tensor], torch.Tensor], episodes: int
) -> Callable[[torch.Tensor], torch.Tensor]:
    """``fn`` (rows -> rows) applied to each copy's ``episodes`` rows on their own, as in a
    rollout of one copy (a network's result may depend on its batch's size in the last bit)."""

    def apply(x: torch.Tensor) -> torch.Tensor:
        return torch.cat([fn(part) for part in x.split(episodes)])

    return apply


def split_copies(
    records: list[dict], extra: dict[str, torch.Tensor], names: Sequence[str], episodes: int
) -> list[tuple[list[dict], dict[str, torch.Tensor]]]:
    """A replicated rollout's ``records`` and ``extra`` (start state, ``trace_*`` ``[T, B, ...]``)
    cut into one ``(records, extra)`` per copy, as that method's own rollout returns them: its
    records named ``names[k]`` and numbered from 0, its traces as long as its longest episode."""
    out = []
    for k, name in enumerate(names):
        rows = slice(k * episodes, (k + 1) * episodes)
        mine = [r | {"method": name, "episode": i} for i, r in enumerate(records[rows])]
        steps = max(r["steps"] for r in mine)
        part = {key: extra[key][rows] for key in START_KEYS}
        part |= {key: v[:steps, rows] for key, v in extra.items() if key.startswith("trace_")}
        out.append((mine, part))
    return out
