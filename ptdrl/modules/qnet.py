"""The PTDRL Q-network: ``state = [z, h, v]`` (290) -> hidden layers -> one Q-value per parameter set.

Built from TorchRL parts: an :class:`~torchrl.modules.MLP` inside a
:class:`~torchrl.modules.QValueActor` (writes ``action_value``, ``chosen_action_value`` and the
greedy ``action``), and an :class:`~torchrl.modules.EGreedyModule` for exploration whose ``eps``
buffer the trainer sets from its own schedule (``ptdrl.training.schedules``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import MLP, EGreedyModule, QValueActor
from torchrl.modules.models.models import DuelingMlpDQNet


def make_q_network(
    state_dim: int,
    num_actions: int,
    hidden: Sequence[int] = (128, 128),
    activation: str = "relu",
    dueling: bool = False,
) -> nn.Module:
    """``[..., state_dim] -> [..., num_actions]`` MLP (the reference: 290 -> 128 -> 128 -> N, ReLU).

    ``dueling``: TorchRL's ``DuelingMlpDQNet`` (Wang et al. 2016), as deep as the plain MLP:
    the hidden layers but the last are shared features, then two heads with one hidden layer
    of the last width, ``V(s)`` and ``A(s, a)``; ``Q = V + A - mean_a A``."""
    if state_dim < 1 or num_actions < 1 or not hidden or any(h < 1 for h in hidden):
        raise ValueError(
            f"Q-network sizes must be positive: state {state_dim}, hidden {list(hidden)}, "
            f"actions {num_actions}"
        )
    activations = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
    if activation not in activations:
        raise ValueError(
            f"qnet.activation must be one of {sorted(activations)}, got {activation!r}"
        )
    act = activations[activation]
    if dueling:
        if len(hidden) < 2:
            raise ValueError(f"a dueling Q-network needs >= 2 hidden layers, got {list(hidden)}")
        *shared, head = list(hidden)
        features = {
            "in_features": state_dim,
            "num_cells": shared[:-1],
            "out_features": shared[-1],
            "activation_class": act,
        }
        output = {"in_features": shared[-1], "depth": 1, "num_cells": head, "activation_class": act}
        return DuelingMlpDQNet(num_actions, 1, features, output)
    return MLP(
        in_features=state_dim,
        out_features=num_actions,
        num_cells=list(hidden),
        activation_class=act,
    )


def make_q_actor(
    state_dim: int,
    num_actions: int,
    hidden: Sequence[int] = (128, 128),
    activation: str = "relu",
    state_key: str = "state",
    dueling: bool = False,
) -> QValueActor:
    """Greedy Q-value actor: reads ``state_key``, writes ``action`` (int64 index) and Q-values."""
    return QValueActor(
        make_q_network(state_dim, num_actions, hidden, activation, dueling),
        in_keys=[state_key],
        spec=Categorical(num_actions),
    )


def make_exploration_policy(actor: QValueActor, num_actions: int) -> TensorDictSequential:
    """``actor`` followed by ε-greedy; set ``policy[-1].eps`` to change ε (the annealing of
    ``EGreedyModule`` itself is not used: the schedule may count episodes, see the trainer)."""
    egreedy = EGreedyModule(Categorical(num_actions), eps_init=1.0, eps_end=1.0)
    return TensorDictSequential(actor, egreedy)


def set_epsilon(policy: TensorDictSequential, eps: float) -> None:
    """Set ε of a policy from :func:`make_exploration_policy`."""
    policy[-1].eps.copy_(torch.as_tensor(float(eps)))
