"""The DDQN parameter tuner: TorchRL collector -> prioritized replay -> Double-DQN updates.

Everything is TorchRL's except the loop itself (:class:`ptdrl.training.off_policy.OffPolicyTrainer`,
which also says how frames and updates are counted): a :class:`~torchrl.collectors.Collector` over
a batched env whose observations hold ``state`` (e.g. NavEnv + ``WorldModelTransform``),
:class:`~torchrl.objectives.DQNLoss` with ``double_dqn=True, delay_value=True`` (online argmax,
target evaluation), :class:`~torchrl.objectives.HardUpdate` / ``SoftUpdate``, a
:class:`~torchrl.data.TensorDictPrioritizedReplayBuffer` and a TorchRL logger. Ablations by config:
``double_dqn=false`` (the plain DQN target), ``prioritized=false`` (uniform replay).

* priorities are ``|δ| + priority_eps`` (TorchRL's ``td_error`` is ``δ²``; Schaul et al. use
  ``|δ|``), raised to ``alpha`` by the sampler; β is annealed linearly over the run's frames.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import (
    LazyTensorStorage,
    TensorDictPrioritizedReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.envs import EnvBase
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from ptdrl.config import bind
from ptdrl.modules.qnet import make_exploration_policy, make_q_actor, set_epsilon
from ptdrl.policies.learned import read_ddqn_checkpoint
from ptdrl.training.off_policy import OffPolicyTrainer
from ptdrl.training.schedules import EpsilonSchedule, linear_anneal


@dataclass(frozen=True)
class DDQNConfig:
    """The DDQN algorithm's hyper-parameters: the ``ddqn`` section (``conf/stage/ddqn.yaml``,
    the one source of their defaults) less the stage's own keys; frames count env steps over all
    envs."""

    total_frames: int
    steps_per_batch: int  # env steps per env between update phases
    learning_starts: int  # frames before the first update (ε-greedy data only)
    updates_per_frame: float  # gradient updates per collected frame (may be < 1)
    batch_size: int  # transitions per update
    lr: float  # Adam
    grad_clip: float  # max global gradient norm
    gamma: float
    loss_function: str  # l2 | smooth_l1 | l1 (TorchRL's names)
    target_update: str  # hard: copy every hard_update_interval updates; soft: Polyak
    hard_update_interval: int
    soft_update_tau: float
    buffer_capacity: int
    alpha: float
    beta_start: float
    beta_end: float
    priority_eps: float
    qnet_hidden: tuple[int, ...]
    qnet_activation: str
    dueling: bool  # dueling Q-network (V + A - mean A)
    double_dqn: bool  # Double DQN target (online argmax, target value); false: max of the target
    prioritized: bool  # prioritized replay (PER); false: uniform replay
    n_step: int  # n-step returns (1: one-step TD)
    reward_scale: float  # rewards are multiplied by this before they are learned
    exploration: EpsilonSchedule
    checkpoint_every: int  # frames between checkpoints (and one at the end)
    seed: int
    compile: bool  # torch.compile the gradient step and the world model's encoder

    def __post_init__(self) -> None:
        checks = {
            "total_frames": self.total_frames > 0,
            "steps_per_batch": self.steps_per_batch > 0,
            "learning_starts": self.learning_starts >= 0,
            "updates_per_frame": self.updates_per_frame > 0,
            "batch_size": self.batch_size > 0,
            "lr": self.lr > 0,
            "grad_clip": self.grad_clip > 0,
            "gamma": 0.0 <= self.gamma < 1.0,
            "hard_update_interval": self.hard_update_interval > 0,
            "soft_update_tau": 0.0 < self.soft_update_tau <= 1.0,
            "buffer_capacity": self.buffer_capacity >= self.batch_size,
            "alpha": self.alpha >= 0,
            "beta_start": 0.0 <= self.beta_start <= 1.0,
            "beta_end": 0.0 <= self.beta_end <= 1.0,
            "priority_eps": self.priority_eps > 0,
            "checkpoint_every": self.checkpoint_every > 0,
            "target_update": self.target_update in ("hard", "soft"),
            "loss_function": self.loss_function in ("l2", "smooth_l1", "l1"),
            "n_step": self.n_step >= 1,
            "reward_scale": math.isfinite(self.reward_scale) and self.reward_scale > 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            values = {name: getattr(self, name) for name in bad}
            raise ValueError(f"config 'ddqn': invalid values {values}")
        if self.total_frames <= self.learning_starts:  # (it would save an untrained Q-network)
            raise ValueError(
                f"config 'ddqn': total_frames {self.total_frames} must exceed learning_starts "
                f"{self.learning_starts}: no update would ever run"
            )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> DDQNConfig:
        """From the ``ddqn`` section's algorithm keys (:func:`ptdrl.config.bind`: unknown,
        missing and mistyped keys are errors that name them)."""
        return bind(cls, values, "ddqn")


class DDQNTrainer(OffPolicyTrainer):
    """Double DQN over parameter-set indices: the policy, loss, target updater, optimizer and
    prioritized replay buffer for ``env``'s specs (the loop: :class:`OffPolicyTrainer`).

    ``make_env(seed)`` must return a batched env (batch ``[B]``) whose observation spec holds
    ``state`` ``[B, S]`` and whose action spec is ``Categorical(N)``.
    """

    NAME = "ddqn"

    def _probe(self, env: EnvBase) -> None:
        self.num_actions = int(env.action_spec.space.n)

    @property
    def shape(self) -> dict[str, int]:
        return {"state_dim": self.state_dim, "num_actions": self.num_actions}

    def _build(self) -> None:
        cfg = self.cfg
        self.actor = make_q_actor(
            self.state_dim,
            self.num_actions,
            cfg.qnet_hidden,
            cfg.qnet_activation,
            dueling=cfg.dueling,
        ).to(self.device)
        self.policy = make_exploration_policy(self.actor, self.num_actions).to(self.device)
        self.loss = DQNLoss(
            self.actor,
            loss_function=cfg.loss_function,
            delay_value=True,
            double_dqn=cfg.double_dqn,
            action_space="categorical",
        )
        self.loss.make_value_estimator(gamma=cfg.gamma)
        if cfg.target_update == "hard":
            self.updater = HardUpdate(
                self.loss, value_network_update_interval=cfg.hard_update_interval
            )
        else:
            self.updater = SoftUpdate(self.loss, tau=cfg.soft_update_tau)
        # fused: one kernel for all parameters (~3x cheaper step than the per-tensor default on
        # CPU; the tiny Q-network makes the update overhead-bound).
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr, fused=True)
        storage = LazyTensorStorage(cfg.buffer_capacity, device=self.device)
        if cfg.prioritized:
            self.buffer = TensorDictPrioritizedReplayBuffer(
                alpha=cfg.alpha,
                beta=cfg.beta_start,
                eps=cfg.priority_eps,
                priority_key="priority",
                storage=storage,
                batch_size=cfg.batch_size,
            )
        else:  # uniform (the PER ablation): DQNLoss then weighs every sample alike
            self.buffer = TensorDictReplayBuffer(storage=storage, batch_size=cfg.batch_size)
        # As TorchRL's sota-implementations: the loss, backward and optimizer step compiled as
        # one function (~1.5x faster on CPU: the tiny Q-network makes the step overhead-bound;
        # equal to eager to float rounding). Compiles at the first update (~10 s). DQNLoss builds
        # its key list lazily, at its first call: built here, else the compiled first update
        # builds it, fails its own guard on it and compiles a second time.
        _ = self.loss.in_keys
        self._learn = torch.compile(self._learn_eager) if cfg.compile else self._learn_eager

    # ------------------------------------------------------------------ schedules
    def epsilon(self) -> float:
        return self.cfg.exploration(self.counters.episodes, self.counters.frames)

    def _explore(self) -> None:
        set_epsilon(self.policy, self.epsilon())

    def _before_updates(self) -> None:
        if not self.cfg.prioritized:
            return
        progress = self.counters.frames / self.total_frames
        self.buffer.sampler.beta = linear_anneal(self.cfg.beta_start, self.cfg.beta_end, progress)

    def _row_extras(self) -> dict[str, float]:
        beta = float(self.buffer.sampler.beta) if self.cfg.prioritized else float("nan")
        return {"epsilon": float(self.policy[-1].eps), "beta": beta}

    def _postfix(self, row: dict) -> dict[str, str]:
        return {"eps": f"{row['epsilon']:.2f}"}

    # ------------------------------------------------------------------ updates
    def _update(self) -> float:
        sample = self.buffer.sample()
        loss, td_error = self._learn(sample)
        if self.cfg.prioritized:
            sample.set("priority", td_error.sqrt())  # |δ|, see the module docstring
            self.buffer.update_tensordict_priority(sample)
        self.updater.step()
        self.counters.updates += 1
        return float(loss)

    def _learn_eager(self, sample: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """One gradient step on ``sample``; returns the loss and the squared TD errors ``[n]``."""
        loss = self.loss(sample)["loss"]
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.cfg.grad_clip)
        self.optimizer.step()
        return loss.detach(), sample.get("td_error")

    # ------------------------------------------------------------------ checkpoints
    def _learner_state(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),  # the online network alone (for load_q_actor)
            "loss_module": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updater_counter": getattr(self.updater, "counter", 0),
        }

    def _load_learner_state(self, state: dict[str, Any]) -> None:
        self.loss.load_state_dict(state["loss_module"])
        self.optimizer.load_state_dict(state["optimizer"])
        if hasattr(self.updater, "counter"):
            self.updater.counter = int(state["updater_counter"])

    def _read_checkpoint(self, path: Path) -> dict[str, Any]:
        return read_ddqn_checkpoint(path)
