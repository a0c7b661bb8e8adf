"""The learned tuner's policy: the greedy Q-network of a DDQN checkpoint
(:class:`ptdrl.training.ddqn.DDQNTrainer` writes it; evaluation and the deployable tuner read it
here, so that neither imports the training code), kept to a fallback set unless it is clearly
better (:class:`FallbackQPolicy`), or averaged over several trainings (:class:`EnsembleQPolicy`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from ptdrl.modules.qnet import make_q_actor

CHECKPOINT = "checkpoint.pt"  # the DDQN stage's file in its run folder
# The weights of the greedy tuner's best learning-curve point (its held-out routes), beside it:
# a policy file (POLICY_FIELDS), not a checkpoint to resume from.
BEST_CURVE = "best_curve.pt"
CHECKPOINT_VERSION = 1


class CheckpointError(RuntimeError):
    """A missing, unreadable or mismatched DDQN checkpoint (the message names file and field)."""


DDQN_FIELDS = (
    "version",
    "config",
    "shape",
    "counters",
    "actor",
    "loss_module",
    "optimizer",
    "buffer",
    "episodes",
    "history",
    "rng",
)


POLICY_FIELDS = ("version", "config", "shape", "actor")  # what a policy is loaded from


def read_checkpoint(path: str | Path, kind: str, fields: tuple[str, ...]) -> dict:
    """The raw checkpoint dict of a tuner run (``kind``: DDQN, TD3), checked for ``fields`` and
    this code's version; every failure a :class:`CheckpointError` naming the file and field."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no {kind} checkpoint")
    try:
        # Our own file: it pickles the replay buffer's sum trees and RNG states, which
        # weights_only loading refuses.
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:
        raise CheckpointError(f"{path}: not a readable {kind} checkpoint ({err})") from err
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: a {kind} checkpoint is a dict, got {type(state).__name__}")
    for name in fields:
        if name not in state:
            raise CheckpointError(f"{path}: {kind} checkpoint has no field '{name}'")
    if state["version"] != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: field 'version' is {state['version']}, this code reads {CHECKPOINT_VERSION}"
        )
    return state


def read_ddqn_checkpoint(path: str | Path) -> dict:
    """The raw checkpoint dict of :meth:`DDQNTrainer.save_checkpoint`, checked field by field."""
    return read_checkpoint(path, "DDQN", DDQN_FIELDS)


def load_q_actor(
    path: str | Path,
    device: str | torch.device = "cpu",
    state_dim: int | None = None,
    num_actions: int | None = None,
):
    """The greedy Q-value actor (online network) of a DDQN checkpoint or policy file
    (:data:`BEST_CURVE`), in eval mode. With
    ``state_dim`` / ``num_actions`` (the state the world model gives, the sets the policy is to
    choose among), a checkpoint of another shape is a :class:`CheckpointError`."""
    return _q_actor(
        read_checkpoint(path, "DDQN", POLICY_FIELDS), path, device, state_dim, num_actions
    )


def _q_actor(
    state: dict,
    path: str | Path,
    device: str | torch.device,
    state_dim: int | None,
    num_actions: int | None,
):
    """:func:`load_q_actor` of an already read policy file ``state`` (``path`` for messages)."""
    shape = state["shape"] if isinstance(state["shape"], dict) else {}
    expected = {
        "state_dim": (state_dim, "the world model's state here has {} values"),
        "num_actions": (num_actions, "the policy is to choose among {} parameter sets"),
    }
    for key, (want, what) in expected.items():
        if want is not None and shape.get(key) != want:
            raise CheckpointError(
                f"{path}: field 'shape.{key}' is {shape.get(key)}, but {what.format(want)}: "
                "a checkpoint trained with another world model, state or parameter sets"
            )
    cfg = state["config"]
    actor = make_q_actor(
        state["shape"]["state_dim"],
        state["shape"]["num_actions"],
        tuple(cfg["qnet_hidden"]),
        cfg["qnet_activation"],
        dueling=bool(cfg.get("dueling", False)),  # (older checkpoints: the plain MLP)
    )
    try:
        actor.load_state_dict(state["actor"])
    except (RuntimeError, KeyError, TypeError) as err:
        raise CheckpointError(f"{path}: field 'actor' does not fit the Q-network: {err}") from err
    return actor.to(device).eval()


def policy_decision_period(path: str | Path) -> int:
    """Control steps per decision of a DDQN checkpoint's policy (``tuner.decision_period`` when it
    was trained; 1, the paper's 10 Hz, for checkpoints that predate the option)."""
    return _decision_period(read_checkpoint(path, "DDQN", POLICY_FIELDS))


def _decision_period(state: dict) -> int:
    return int((state.get("tuner") or {}).get("decision_period", 1))


def _state_kind(state: dict) -> str:
    return str((state.get("tuner") or {}).get("state", "zhv"))


def policy_state_kind(path: str | Path) -> str:
    """The state a DDQN checkpoint's policy reads (``tuner.state`` when it was trained; ``zhv``
    for checkpoints that predate the option)."""
    return _state_kind(read_checkpoint(path, "DDQN", POLICY_FIELDS))


class FallbackQPolicy(TensorDictModuleBase):
    """The greedy Q-policy that keeps a fallback action unless the learned values say clearly
    otherwise: per env it takes the Q-argmax where its value beats the fallback action's by more
    than ``margin`` (Q units: the discounted reward's), else the fallback (e.g. the best fixed
    set's index). ``margin`` 0 is the greedy policy but for exact ties; ``inf`` the fallback
    alone. A conservative rule in the spirit of safe policy improvement with a baseline
    (SPIBB, Laroche et al. 2019) for a Q-function whose per-decision advantages are smaller than
    its estimation noise (docs/results/2026-12-24_headroom); TorchRL has no such module.
    ``actor``: a TorchRL ``QValueActor`` (writes ``action_value [..., A]`` and ``action``)."""

    def __init__(
        self, actor: Callable[[TensorDictBase], TensorDictBase], fallback: int, margin: float
    ) -> None:
        super().__init__()
        if not margin >= 0:  # (also refuses nan)
            raise ValueError(f"fallback margin must be >= 0 (or inf), got {margin}")
        self.actor, self.fallback, self.margin = actor, int(fallback), float(margin)
        self.in_keys, self.out_keys = ["state"], ["action"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        td = self.actor(tensordict)
        q = td.get("action_value")
        best = q.argmax(-1)
        gain = q.gather(-1, best.unsqueeze(-1)).squeeze(-1) - q[..., self.fallback]
        keep = ~(gain > self.margin)  # (margin inf: the fallback everywhere)
        return td.set("action", torch.where(keep, torch.full_like(best, self.fallback), best))


class EnsembleQPolicy(TensorDictModuleBase):
    """The greedy policy on the mean Q-values of several trained Q-networks (independent trainings
    of one configuration on one world model: the same state, sets and discount), as a deployment
    of several training seeds at once: averaging cancels part of each training's estimation noise
    (as Averaged-DQN, Anschel et al. 2017, does with snapshots of one training). Writes
    ``action_value`` (the mean ``[..., A]``), ``chosen_action_value`` and ``action`` (the
    argmax, ties to the lowest index), so that
    :class:`FallbackQPolicy` can wrap it. ``actors``: TorchRL ``QValueActor`` s. (tensordict's
    ``EnsembleModule`` vmaps freshly initialised copies of one module; these are networks loaded
    from their own files, and a Python loop over a handful of them per step costs nothing.)"""

    def __init__(self, actors: Sequence[torch.nn.Module]) -> None:
        super().__init__()
        if len(actors) < 1:
            raise ValueError("an ensemble needs at least one Q-network")
        self.actors = torch.nn.ModuleList(actors)  # (.to(device), .eval() reach every member)
        self.in_keys = ["state"]
        self.out_keys = ["action_value", "chosen_action_value", "action"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        qs = [actor(tensordict).get("action_value") for actor in self.actors]
        q = torch.stack(qs).mean(0)
        action = q.argmax(-1)
        chosen = q.gather(-1, action.unsqueeze(-1))  # (as QValueActor writes it: [..., 1])
        tensordict.set("action_value", q).set("chosen_action_value", chosen)
        return tensordict.set("action", action)


def load_q_ensemble(
    paths: Sequence[str | Path],
    device: str | torch.device = "cpu",
    state_dim: int | None = None,
    num_actions: int | None = None,
):
    """One greedy Q-actor for one path, else an :class:`EnsembleQPolicy` of every path's actor.
    The first member is checked as :func:`load_q_actor` checks (``state_dim``, ``num_actions``);
    the others must agree with it on what the policy reads and does: state size, number of sets,
    decision period and state kind (else a :class:`CheckpointError` naming the file). That they
    were trained on the same world model is the caller's to ensure (the state has the same
    shape whatever weights produced it)."""
    if not paths:
        raise ValueError("load_q_ensemble needs at least one checkpoint")
    actors: list = []
    for path in paths:  # (each file read once: a DDQN checkpoint holds its replay buffer)
        state = read_checkpoint(path, "DDQN", POLICY_FIELDS)
        actors.append(_q_actor(state, path, device, state_dim, num_actions))
        if len(actors) == 1:
            period, kind = _decision_period(state), _state_kind(state)
            state_dim, num_actions = state["shape"]["state_dim"], state["shape"]["num_actions"]
        got = (_decision_period(state), _state_kind(state))
        if got != (period, kind):
            raise CheckpointError(
                f"{path}: decision period {got[0]} and state {got[1]!r}, but the ensemble's "
                f"first member ({paths[0]}) has {period} and {kind!r}"
            )
    return actors[0] if len(actors) == 1 else EnsembleQPolicy(actors)
