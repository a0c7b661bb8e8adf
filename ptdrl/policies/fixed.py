"""The Default and fixed-set baselines: one parameter set, always."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class FixedSetPolicy(TensorDictModuleBase):
    """Always parameter set ``index`` (the Default and fixed-set baselines)."""

    def __init__(self, index: int) -> None:
        super().__init__()
        self.index = int(index)
        self.in_keys: list[str] = []
        self.out_keys = ["action"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = torch.full(
            tensordict.batch_size, self.index, dtype=torch.long, device=tensordict.device
        )
        return tensordict.set("action", action)
