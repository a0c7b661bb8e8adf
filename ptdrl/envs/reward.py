"""The paper's reward, in one place for the env, the evaluation and the plots.

Per control step (``../shared/DESIGN.md``, config group ``conf/reward/``)::

    r = |v| * (-w if min_dist < d else 1) - v_max

``|v|`` the robot's linear speed (m/s), ``min_dist`` the smallest lidar range (m, humans
included), ``d`` the safety distance (m), ``w`` the weight of driving close, ``v_max`` (m/s) the
robot's maximal velocity: by default the largest ``max_vel_x`` among the parameter sets, so that
every step's reward is <= 0. On top of it NavEnv adds a collision penalty on a crash (default
``v_max (1 + w) / (1 - gamma)``, the discounted cost of the worst continuation, so that ending
early never pays) and ``success_reward`` on arrival.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ptdrl.config import require


@dataclass(frozen=True)
class RewardConfig:
    """Reward parameters; defaults in ``conf/reward/``. ``None`` means derived (see module)."""

    w: float
    d: float  # m
    v_max: float | None  # m/s; None: the largest max_vel_x among the sets
    collision_penalty: float | None  # None: v_max (1 + w) / (1 - gamma)
    success_reward: float
    gamma: float

    def __post_init__(self) -> None:
        checks = {
            "w": (self.w >= 0, ">= 0 (a negative w pays for closeness to people)"),
            "d": (self.d > 0, "> 0 m"),
            "gamma": (0 <= self.gamma < 1, "in [0, 1)"),
            "success_reward": (abs(self.success_reward) < float("inf"), "finite"),
            "v_max": (self.v_max is None or self.v_max > 0, "> 0 m/s or null"),
            "collision_penalty": (
                self.collision_penalty is None or 0 <= self.collision_penalty < float("inf"),
                ">= 0 (it is subtracted) or null",
            ),
        }
        require("reward", self, checks)

    def resolve_v_max(self, max_vel_x: torch.Tensor) -> float:
        """``v_max`` (m/s): the configured one, else :func:`default_v_max` of the sets'
        ``max_vel_x [N]``."""
        return float(self.v_max) if self.v_max is not None else default_v_max(max_vel_x)

    def resolve_collision_penalty(self, v_max: float) -> float:
        """The collision penalty (>= 0, subtracted on a crash): the configured one, else
        :func:`default_collision_penalty`."""
        if self.collision_penalty is not None:
            return float(self.collision_penalty)
        return default_collision_penalty(v_max, self.w, self.gamma)


def default_v_max(max_vel_x: torch.Tensor) -> float:
    """The largest ``max_vel_x`` (m/s) of the parameter sets ``[N]``: every step's reward <= 0."""
    return float(max_vel_x.max())


def default_collision_penalty(v_max: float, w: float, gamma: float) -> float:
    """``v_max (1 + w) / (1 - gamma)``: the discounted cost of the worst possible continuation
    (every later step at ``-v_max - w v_max``), so a crash is never cheaper than going on."""
    return v_max * (1 + w) / (1 - gamma)


def step_reward(
    speed: torch.Tensor,
    min_dist: torch.Tensor,
    w: float | torch.Tensor,
    d: float,
    v_max: float,
) -> torch.Tensor:
    """The paper's per-step reward ``|v| * (-w if min_dist < d else 1) - v_max``.

    ``speed`` (m/s, already ``|v|``) and ``min_dist`` (m) broadcast together (e.g. ``[B]``);
    ``w`` is a number or a tensor that broadcasts with them, so several weights go at once
    (``w [K, 1]`` with ``[B]`` inputs gives ``[K, B]``). ``d`` in m, ``v_max`` in m/s. The
    result has ``speed``'s dtype (``w`` is cast to it) and the broadcast shape.
    """
    w = torch.as_tensor(w, dtype=speed.dtype, device=speed.device)
    return speed * torch.where(min_dist < d, -w, 1.0) - v_max
