"""The tuner's decision rate: it chooses a parameter set every ``period`` control steps
(``tuner.decision_period``; 1: every 0.1 s step, the paper's 10 Hz; 10: 1 Hz) and holds it between.

Training sees the semi-MDP of that schedule: :class:`DecisionPeriod`, a transform on the tuner env,
runs up to ``period`` NavEnv steps per env step with the chosen action and sums their rewards; an
env whose episode ends inside the period keeps the observation and flags of its last step and
collects no more reward. TorchRL's ``FrameSkipTransform`` does not do this in a batched env (it
sums rewards past a ``done`` and returns the flags of the period's last step, which can undo a
collision), and it feeds each repeated step the memory of the first, hence this transform.

Evaluation, the learning curve and deployment step the env every 0.1 s and hold the action instead:
:class:`HoldAction` asks the policy at episode steps 0, period, 2 period, ... (the same decision
schedule as training) and repeats its last action in between.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.transforms import Transform


class DecisionPeriod(Transform):
    """Up to ``period`` steps of the parent env per step (see the module); ``period`` 1 is the
    identity. Place it after the transforms whose state must follow every inner step (the world
    model), before ``RewardSum`` (which then sums decision rewards, the same total) and before
    any transform with an inverse on the action such as ``ActionScaling`` (this one receives the
    env's action and steps the transforms before it, which would rescale it twice)."""

    def __init__(self, period: int) -> None:
        if int(period) < 1:
            raise ValueError(f"config 'tuner.decision_period' must be >= 1 step, got {period}")
        super().__init__()
        self.period = int(period)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self.period == 1:
            return next_tensordict
        parent = self.parent
        if parent is None:
            raise RuntimeError("DecisionPeriod needs a parent env (use it in a TransformedEnv)")
        action = tensordict.get("action")
        out = next_tensordict
        done = out.get("done").clone()  # [B, 1]
        reward = out.get("reward").clone()
        for _ in range(self.period - 1):
            if bool(done.all()):
                break
            # the next inner step reads the last one's observation (the world model's memory)
            carry = out.clone(False).set("action", action)
            inner = parent._step(carry)
            live = ~done
            reward = reward + torch.where(live, inner.get("reward"), 0.0)
            out = inner.where(live.reshape(-1), out)  # finished envs keep their last step
            done = done | inner.get("done")
        return out.set("reward", reward)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class HoldAction(TensorDictModuleBase):
    """``policy`` asked at episode steps ``0, period, 2 period, ...`` (the observation's
    ``episode_step``), its last action repeated in between, per env."""

    def __init__(self, policy: Callable[[TensorDictBase], TensorDictBase], period: int) -> None:
        super().__init__()
        if int(period) < 1:
            raise ValueError(f"decision period must be >= 1 step, got {period}")
        self.policy, self.period = policy, int(period)
        self.in_keys, self.out_keys = ["episode_step"], ["action"]
        self._last: torch.Tensor | None = None

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        td = self.policy(tensordict)
        if self.period == 1:
            return td
        action = td.get("action")
        decide = tensordict.get("episode_step").reshape(-1) % self.period == 0
        if self._last is None or self._last.shape != action.shape:
            self._last = action.clone()
        mask = decide.reshape(-1, *[1] * (action.ndim - 1))
        held = torch.where(mask, action, self._last)
        self._last = held.clone()
        return td.set("action", held)
