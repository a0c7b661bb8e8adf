"""The networks of the continuous (APPLR-style) tuner: a deterministic actor and a Q-critic.

Both read ``state`` (the tuner's state, e.g. ``[z, h, v]``); actions are the DWA parameters
normalised to ``[-1, 1]`` (TorchRL's ``ActionScaling`` on the env maps them onto the ranges of
``ptdrl.params.ParamRanges``), so one exploration noise and one TD3 target-smoothing noise fit every
parameter. Built from TorchRL parts: :class:`~torchrl.modules.MLP`, :class:`~torchrl.modules.Actor`,
:class:`~torchrl.modules.ValueOperator` and :class:`~torchrl.modules.AdditiveGaussianModule`.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, Actor, AdditiveGaussianModule, ValueOperator

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


def unit_action_spec(action_dim: int) -> Bounded:
    """``[-1, 1]^action_dim``: the normalised parameters."""
    return Bounded(-1.0, 1.0, shape=(action_dim,))


def _mlp(in_features: int, out_features: int, hidden: Sequence[int], activation: str) -> MLP:
    if in_features < 1 or out_features < 1 or not hidden or any(h < 1 for h in hidden):
        raise ValueError(
            f"network sizes must be positive: in {in_features}, hidden {list(hidden)}, "
            f"out {out_features}"
        )
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(hidden),
        activation_class=ACTIVATIONS[activation],
    )


def make_param_actor(
    state_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256), activation: str = "relu"
) -> Actor:
    """``state [.., S] -> action [.., A]`` in ``[-1, 1]`` (an MLP, then tanh)."""
    net = nn.Sequential(_mlp(state_dim, action_dim, hidden, activation), nn.Tanh())
    return Actor(net, in_keys=["state"], spec=unit_action_spec(action_dim))


def make_param_critic(
    state_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256), activation: str = "relu"
) -> ValueOperator:
    """``[state, action] -> state_action_value [.., 1]`` (TorchRL's MLP concatenates its
    inputs)."""
    net = _mlp(state_dim + action_dim, 1, hidden, activation)
    return ValueOperator(net, in_keys=["state", "action"])


def make_gaussian_exploration(actor: Actor, action_dim: int) -> TensorDictSequential:
    """``actor`` then additive Gaussian noise, projected back onto ``[-1, 1]``; set
    ``policy[-1].sigma`` to change the noise (the trainer's schedule counts frames)."""
    noise = AdditiveGaussianModule(
        unit_action_spec(action_dim), sigma_init=1.0, sigma_end=1.0, annealing_num_steps=1
    )
    return TensorDictSequential(actor, noise)


def set_sigma(policy: TensorDictSequential, sigma: float) -> None:
    """Set σ of a policy from :func:`make_gaussian_exploration`."""
    policy[-1].sigma.copy_(torch.as_tensor(float(sigma)))
