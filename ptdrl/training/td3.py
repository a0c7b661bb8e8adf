"""The continuous (APPLR-style) parameter tuner: TorchRL collector -> uniform replay -> TD3.

APPLR (Xu et al. 2021, "APPLR: Adaptive Planner Parameter Learning from Reinforcement"; its code:
Daffan/ros_jackal) tunes the DWA's parameters themselves, every step, with TD3 (Fujimoto et al.
2018). Here: :class:`~torchrl.objectives.TD3Loss` (two Q-critics, target-policy smoothing
``policy_noise`` clipped at ``noise_clip``), a :class:`~torchrl.objectives.SoftUpdate` of the
target networks at every actor update, the actor updated every ``policy_delay`` critic updates,
Gaussian exploration noise annealed linearly over frames, and a uniform
:class:`~torchrl.data.TensorDictReplayBuffer`. The loop, the update schedule, n-step returns and
resume are :class:`ptdrl.training.off_policy.OffPolicyTrainer`'s, as for the DDQN tuner.

Actions are the parameters normalised to ``[-1, 1]`` (``ptdrl.modules.actor_critic``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.objectives import SoftUpdate, TD3Loss

from ptdrl.config import bind
from ptdrl.modules.actor_critic import (
    make_gaussian_exploration,
    make_param_actor,
    make_param_critic,
    set_sigma,
    unit_action_spec,
)
from ptdrl.policies.continuous import read_td3_checkpoint
from ptdrl.training.off_policy import OffPolicyTrainer
from ptdrl.training.schedules import linear_anneal


@dataclass(frozen=True)
class TD3Config:
    """The TD3 tuner's hyper-parameters: the ``applr`` section (``conf/stage/applr.yaml``) less the
    stage's own keys; frames count env steps over all envs."""

    total_frames: int
    steps_per_batch: int  # env steps per env between update phases
    learning_starts: int  # frames of noisy-policy data before the first update
    updates_per_frame: float  # critic updates per collected frame (may be < 1)
    batch_size: int
    actor_lr: float  # Adam
    critic_lr: float
    grad_clip: float  # max global gradient norm of each network
    gamma: float
    tau: float  # Polyak factor of the target networks
    policy_delay: int  # critic updates per actor (and target) update
    policy_noise: float  # target-policy smoothing noise (normalised action units)
    noise_clip: float
    exploration_start: float  # σ of the exploration noise (normalised units), linear over
    exploration_end: float  # exploration_frames frames, then exploration_end
    exploration_frames: int
    buffer_capacity: int
    hidden: tuple[int, ...]  # hidden layers of the actor and of each critic
    activation: str
    n_step: int  # n-step returns (1: one-step TD)
    reward_scale: float
    checkpoint_every: int
    seed: int
    compile: bool  # torch.compile the world model's encoder (the updates run eager)

    def __post_init__(self) -> None:
        checks = {
            "total_frames": self.total_frames > 0,
            "steps_per_batch": self.steps_per_batch > 0,
            "learning_starts": self.learning_starts >= 0,
            "updates_per_frame": self.updates_per_frame > 0,
            "batch_size": self.batch_size > 0,
            "actor_lr": self.actor_lr > 0,
            "critic_lr": self.critic_lr > 0,
            "grad_clip": self.grad_clip > 0,
            "gamma": 0.0 <= self.gamma < 1.0,
            "tau": 0.0 < self.tau <= 1.0,
            "policy_delay": self.policy_delay >= 1,
            "policy_noise": self.policy_noise >= 0,
            "noise_clip": self.noise_clip >= 0,
            "exploration_start": self.exploration_start >= 0,
            "exploration_end": 0 <= self.exploration_end <= self.exploration_start,
            "exploration_frames": self.exploration_frames > 0,
            "buffer_capacity": self.buffer_capacity >= self.batch_size,
            "n_step": self.n_step >= 1,
            "reward_scale": math.isfinite(self.reward_scale) and self.reward_scale > 0,
            "checkpoint_every": self.checkpoint_every > 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            values = {name: getattr(self, name) for name in bad}
            raise ValueError(f"config 'applr': invalid values {values}")
        if self.total_frames <= self.learning_starts:  # (it would save an untrained actor)
            raise ValueError(
                f"config 'applr': total_frames {self.total_frames} must exceed learning_starts "
                f"{self.learning_starts}: no update would ever run"
            )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> TD3Config:
        return bind(cls, values, "applr")


class TD3Trainer(OffPolicyTrainer):
    """TD3 over continuous parameters. ``make_env(seed)`` must return a batched env whose
    observation spec holds ``state [B, S]`` and whose action spec is ``[B, A]`` in ``[-1, 1]``
    (NavEnv with ``param_ranges`` behind ``ActionScaling``)."""

    NAME = "td3"

    def _probe(self, env: EnvBase) -> None:
        spec = env.action_spec
        self.action_dim = int(spec.shape[-1])
        low, high = spec.space.low, spec.space.high
        if not (torch.all(low == -1.0) and torch.all(high == 1.0)):
            raise ValueError("TD3Trainer: the env's actions must be normalised to [-1, 1]")

    @property
    def shape(self) -> dict[str, int]:
        return {"state_dim": self.state_dim, "action_dim": self.action_dim}

    def _build(self) -> None:
        cfg, dev = self.cfg, self.device
        self.actor = make_param_actor(
            self.state_dim, self.action_dim, cfg.hidden, cfg.activation
        ).to(dev)
        critic = make_param_critic(self.state_dim, self.action_dim, cfg.hidden, cfg.activation)
        self.policy = make_gaussian_exploration(self.actor, self.action_dim).to(dev)
        self.loss = TD3Loss(
            self.actor,
            critic.to(dev),
            action_spec=unit_action_spec(self.action_dim),
            num_qvalue_nets=2,
            policy_noise=cfg.policy_noise,
            noise_clip=cfg.noise_clip,
            loss_function="l2",
        )
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.actor_params = list(self.loss.actor_network_params.flatten_keys().values())
        self.critic_params = list(self.loss.qvalue_network_params.flatten_keys().values())
        self.actor_optimizer = torch.optim.Adam(self.actor_params, lr=cfg.actor_lr)
        self.critic_optimizer = torch.optim.Adam(self.critic_params, lr=cfg.critic_lr)
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.buffer_capacity, device=dev),
            batch_size=cfg.batch_size,
        )

    # ------------------------------------------------------------------ schedules
    def sigma(self) -> float:
        progress = self.counters.frames / self.cfg.exploration_frames
        return linear_anneal(self.cfg.exploration_start, self.cfg.exploration_end, progress)

    def _explore(self) -> None:
        set_sigma(self.policy, self.sigma())

    def _row_extras(self) -> dict[str, float]:
        return {"sigma": float(self.policy[-1].sigma)}

    def _postfix(self, row: dict) -> dict[str, str]:
        return {"sigma": f"{row['sigma']:.2f}"}

    # ------------------------------------------------------------------ updates
    def _update(self) -> float:
        """One critic update; every ``policy_delay``-th also an actor and a target update.
        Returns the critic's loss."""
        sample = self.buffer.sample()
        losses = self.loss(sample)
        self.counters.updates += 1
        update_actor = self.counters.updates % self.cfg.policy_delay == 0
        self.critic_optimizer.zero_grad(set_to_none=True)
        self.actor_optimizer.zero_grad(set_to_none=True)
        losses["loss_qvalue"].backward()
        if update_actor:
            # the actor's loss reads detached critic parameters (TD3Loss), so its gradient
            # reaches the actor alone; both backward passes run before either step changes a
            # parameter that the other's graph saved
            losses["loss_actor"].backward()
        torch.nn.utils.clip_grad_norm_(self.critic_params, self.cfg.grad_clip)
        self.critic_optimizer.step()
        if update_actor:
            torch.nn.utils.clip_grad_norm_(self.actor_params, self.cfg.grad_clip)
            self.actor_optimizer.step()
            self.updater.step()
        return float(losses["loss_qvalue"].detach())

    # ------------------------------------------------------------------ checkpoints
    def _learner_state(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),  # the online actor alone (load_param_actor)
            "loss_module": self.loss.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
        }

    def _load_learner_state(self, state: dict[str, Any]) -> None:
        self.loss.load_state_dict(state["loss_module"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])

    def _read_checkpoint(self, path: Path) -> dict[str, Any]:
        return read_td3_checkpoint(path)
