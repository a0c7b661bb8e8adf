"""Small batched TorchRL envs with a known optimal policy, to check the DDQN stage in seconds.

They write the observation ``state`` (as NavEnv + ``WorldModelTransform`` does); all but
:class:`TargetEnv` take a ``Categorical(N)`` action, so the DDQN trainer runs on them unchanged.

* :class:`ContextEnv` — the PTDRL problem in miniature: a hidden context (``open`` / ``crowd``,
  persistent, switching with probability ``switch_prob`` per step) is visible in ``state``, and
  the best "parameter set" depends on it.
* :class:`TargetEnv` — continuous actions (for the TD3 tuner): ``state`` is a random point, the
  best action a known function of it.
* :class:`ChainEnv` — a corridor of ``length`` cells; only reaching the end pays, so the value
  must be bootstrapped through ``length - 1`` steps (checks ``gamma`` and ``terminated``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase


class _ToyEnv(EnvBase):
    """Shared specs and seeding: ``state [B, S]``, ``action [B]`` in ``0..N-1``, ``reward [B, 1]``."""

    def __init__(self, batch_size: int, state_dim: int, num_actions: int, seed: int) -> None:
        super().__init__(batch_size=torch.Size([batch_size]), device="cpu")
        b = (batch_size,)
        self.observation_spec = Composite(
            state=Unbounded(shape=(*b, state_dim)),
            episode_step=Bounded(0, 10**9, shape=(*b, 1), dtype=torch.int64),
            shape=b,
        )
        self.action_spec = Categorical(num_actions, shape=b)
        self.reward_spec = Unbounded(shape=(*b, 1))
        flag = Binary(1, shape=(*b, 1), dtype=torch.bool)
        self.done_spec = Composite(
            done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=b
        )
        self.generator = torch.Generator()
        self._set_seed(seed)

    def _set_seed(self, seed: int | None) -> None:
        self.generator.manual_seed(int(seed or 0))

    def _transition(
        self, reward: torch.Tensor, terminated: torch.Tensor, truncated: torch.Tensor
    ) -> TensorDict:
        """The step's output: observation, ``reward [B, 1]`` and the done flags ``[B, 1]``."""
        return TensorDict(
            {
                **self._obs(),
                "reward": reward.unsqueeze(-1),
                "done": truncated | terminated,
                "terminated": terminated,
                "truncated": truncated,
            },
            batch_size=self.batch_size,
        )

    def _reset_mask(self, tensordict: TensorDictBase | None) -> torch.Tensor:
        b = self.batch_size[0]
        if tensordict is None or "_reset" not in tensordict.keys():
            return torch.ones(b, dtype=torch.bool)
        return tensordict.get("_reset").reshape(b)


class ContextEnv(_ToyEnv):
    """Per env a context ``c in {0, 1}``; ``state = [onehot(c), noise]`` (``noise_dims`` N(0,1)).

    Reward ``rewards[c][a]`` per step; episodes last ``length`` steps (a truncation). Default
    rewards: action 0 is right in context 0, action 1 in context 1, action 2 is a safe middle.
    """

    def __init__(
        self,
        batch_size: int = 8,
        length: int = 20,
        switch_prob: float = 0.1,
        rewards: tuple[tuple[float, ...], ...] = ((0.0, -1.0, -0.4), (-1.0, 0.0, -0.4)),
        noise_dims: int = 2,
        seed: int = 0,
    ) -> None:
        self.rewards = torch.tensor(rewards, dtype=torch.float32)
        self.length, self.switch_prob, self.noise_dims = length, switch_prob, noise_dims
        super().__init__(batch_size, 2 + noise_dims, self.rewards.shape[1], seed)
        self.context = torch.zeros(batch_size, dtype=torch.long)
        self.step_count = torch.zeros(batch_size, dtype=torch.long)

    def _state(self) -> torch.Tensor:
        b = self.batch_size[0]
        noise = torch.randn(b, self.noise_dims, generator=self.generator)
        return torch.cat([torch.nn.functional.one_hot(self.context, 2).float(), noise], -1)

    def _obs(self) -> dict:
        return {"state": self._state(), "episode_step": self.step_count.unsqueeze(-1).clone()}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        b = self.batch_size[0]
        fresh = torch.randint(2, (b,), generator=self.generator)
        self.context = torch.where(mask, fresh, self.context)
        self.step_count = torch.where(mask, 0, self.step_count)
        return TensorDict(self._obs(), batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(-1).long()
        reward = self.rewards[self.context, action]
        b = self.batch_size[0]
        switch = torch.rand(b, generator=self.generator) < self.switch_prob
        self.context = torch.where(switch, 1 - self.context, self.context)
        self.step_count = self.step_count + 1
        truncated = (self.step_count >= self.length).unsqueeze(-1)
        terminated = torch.zeros_like(truncated)
        return self._transition(reward, terminated, truncated)


class ChainEnv(_ToyEnv):
    """Cells ``0..length-1``; action 1 moves right, action 0 left (floored at 0). Reaching the
    last cell pays ``goal_reward`` and terminates; every other step pays 0; ``max_steps`` truncates.
    ``state`` = one-hot of the cell. Optimal: always right, ``Q*(s, right) = gamma^(length-2-s)``.
    """

    def __init__(
        self,
        batch_size: int = 8,
        length: int = 6,
        max_steps: int = 30,
        goal_reward: float = 1.0,
        seed: int = 0,
    ) -> None:
        self.length, self.max_steps, self.goal_reward = length, max_steps, goal_reward
        super().__init__(batch_size, length, 2, seed)
        self.cell = torch.zeros(batch_size, dtype=torch.long)
        self.step_count = torch.zeros(batch_size, dtype=torch.long)

    def _obs(self) -> dict:
        return {
            "state": torch.nn.functional.one_hot(self.cell, self.length).float(),
            "episode_step": self.step_count.unsqueeze(-1).clone(),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        self.cell = torch.where(mask, 0, self.cell)
        self.step_count = torch.where(mask, 0, self.step_count)
        return TensorDict(self._obs(), batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(-1).long()
        self.cell = (self.cell + torch.where(action == 1, 1, -1)).clamp(0, self.length - 1)
        self.step_count = self.step_count + 1
        at_goal = self.cell == self.length - 1
        reward = torch.where(at_goal, self.goal_reward, 0.0)
        terminated = at_goal.unsqueeze(-1)
        truncated = (self.step_count >= self.max_steps).unsqueeze(-1) & ~terminated
        return self._transition(reward, terminated, truncated)


class TargetEnv(_ToyEnv):
    """A contextual bandit with continuous actions in ``[-1, 1]^A``: ``state`` ~ U[-1, 1]^A,
    fresh each step; reward ``-|a - target(s)|^2`` with ``target(s) = clip(scale * s + offset,
    -1, 1)`` (per dimension); episodes last ``length`` steps (a truncation). The optimal action
    is ``target(s)``, and the greedy action error measures what a learner found."""

    def __init__(
        self,
        batch_size: int = 16,
        action_dim: int = 2,
        length: int = 10,
        scale: float = 0.8,
        offset: float = 0.1,
        seed: int = 0,
    ) -> None:
        self.length, self.scale, self.offset = length, scale, offset
        super().__init__(batch_size, action_dim, 2, seed)
        self.action_spec = Bounded(-1.0, 1.0, shape=(batch_size, action_dim))
        self.state = torch.zeros(batch_size, action_dim)
        self.step_count = torch.zeros(batch_size, dtype=torch.long)

    def target(self, state: torch.Tensor) -> torch.Tensor:
        """The optimal action ``[..., A]`` of ``state [..., A]``."""
        return (self.scale * state + self.offset).clamp(-1.0, 1.0)

    def _obs(self) -> dict:
        return {"state": self.state.clone(), "episode_step": self.step_count.unsqueeze(-1).clone()}

    def _draw(self) -> torch.Tensor:
        return torch.rand(self.state.shape, generator=self.generator) * 2 - 1

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        self.state = torch.where(mask[:, None], self._draw(), self.state)
        self.step_count = torch.where(mask, 0, self.step_count)
        return TensorDict(self._obs(), batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(self.state.shape)
        reward = -((action - self.target(self.state)) ** 2).sum(-1)
        self.state = self._draw()
        self.step_count = self.step_count + 1
        truncated = (self.step_count >= self.length).unsqueeze(-1)
        return self._transition(reward, torch.zeros_like(truncated), truncated)
