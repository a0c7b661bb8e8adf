"""The data-collection policy of the reference code: random parameter sets, each held for a
random number of control steps."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class RandomSwitchPolicy(TensorDictModuleBase):
    """Per env, a uniformly random parameter set held for ``U{min_hold..max_hold}`` steps.

    Writes ``action [B]`` (int64). Batched: the hold counters live in ``[B]`` tensors.
    """

    RUNTIME_STATE = ("generator", "current", "remaining")  # ptdrl.collectors.resume saves them

    def __init__(
        self, num_sets: int, batch_size: int, min_hold: int = 1, max_hold: int = 20, seed: int = 0
    ) -> None:
        super().__init__()
        self.in_keys: list[str] = []
        self.out_keys = ["action"]
        if num_sets < 1 or not 1 <= min_hold <= max_hold:
            raise ValueError(
                f"need num_sets >= 1 and 1 <= min_hold <= max_hold, got {num_sets}, {min_hold}, {max_hold}"
            )
        self.num_sets, self.min_hold, self.max_hold = num_sets, min_hold, max_hold
        self.generator = torch.Generator().manual_seed(seed)
        self.current = torch.zeros(batch_size, dtype=torch.long)
        self.remaining = torch.zeros(batch_size, dtype=torch.long)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        b = self.current.shape[0]
        switch = self.remaining <= 0
        new_set = torch.randint(self.num_sets, (b,), generator=self.generator)
        hold = torch.randint(self.min_hold, self.max_hold + 1, (b,), generator=self.generator)
        self.current = torch.where(switch, new_set, self.current)
        self.remaining = torch.where(switch, hold, self.remaining) - 1
        return tensordict.set("action", self.current.to(tensordict.device))
