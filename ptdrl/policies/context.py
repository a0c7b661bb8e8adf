"""The evaluation's baseline policies over a NavEnv's parameter sets (batched, no env loop).

* :class:`~ptdrl.policies.fixed.FixedSetPolicy` — Default and each fixed set;
* :class:`ContextSetPolicy` — APPLD: a context picks its set (open -> 0, curve -> 1,
  obstacles -> 2, corridor -> 3 by default), the context coming from a classifier on the lidar
  scan (APPLD) or from the simulator's ground truth (APPLD-oracle);
* :class:`~ptdrl.policies.random_switch.RandomSwitchPolicy` — random switching.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from ptdrl.envs.contexts import CONTEXTS

APPLD_SETS = {"open": 0, "curve": 1, "obstacles": 2, "corridor": 3}


def context_set_table(
    context_sets: Mapping[str, int], set_names: list[str] | tuple[str, ...]
) -> torch.Tensor:
    """``[4]`` set index per context (``CONTEXTS`` order) from ``{context: set name or index}``;
    an unknown context or set is an error naming it."""
    missing = sorted(set(CONTEXTS) - set(context_sets))
    unknown = sorted(set(context_sets) - set(CONTEXTS))
    if missing or unknown:
        raise ValueError(
            f"config 'appld.context_sets': needs exactly {list(CONTEXTS)}; missing {missing}, "
            f"unknown {unknown}"
        )
    table = []
    for ctx in CONTEXTS:
        ref = str(context_sets[ctx])
        if ref not in set_names:
            raise ValueError(
                f"config 'appld.context_sets': set {ref!r} for {ctx!r} is not one of {list(set_names)}"
            )
        table.append(list(set_names).index(ref))
    return torch.tensor(table, dtype=torch.long)


class ContextSetPolicy(TensorDictModuleBase):
    """``action = table[context]``; ``context`` from ``classifier(scan)`` or, without one, the
    observation's ground-truth ``context`` (the oracle). Writes ``action`` and ``context_used``."""

    def __init__(
        self,
        table: torch.Tensor,
        classifier: Callable[[torch.Tensor], torch.Tensor] | None = None,
    ) -> None:
        super().__init__()
        self.table = table.long()
        self.classifier = classifier
        self.in_keys = ["scan"] if classifier is not None else ["context"]
        self.out_keys = ["action", "context_used"]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.classifier is not None:
            context = self.classifier(tensordict.get("scan"))
        else:
            context = tensordict.get("context")
        context = context.reshape(tensordict.batch_size).long()
        tensordict.set("context_used", context)
        return tensordict.set("action", self.table.to(context.device)[context])
