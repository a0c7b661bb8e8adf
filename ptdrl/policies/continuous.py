"""The continuous (APPLR-style) tuner's policy: the actor of a TD3 checkpoint
(:class:`ptdrl.training.td3.TD3Trainer` writes it; evaluation reads it here, so that it does not
import the training code)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torchrl.modules import Actor

from ptdrl.modules.actor_critic import make_param_actor
from ptdrl.params import ParamRanges, param_ranges_from_config
from ptdrl.policies.learned import CheckpointError, read_checkpoint

FIELDS = (
    "version",
    "config",
    "shape",
    "tuner",
    "counters",
    "actor",
    "loss_module",
    "actor_optimizer",
    "critic_optimizer",
    "buffer",
    "episodes",
    "history",
    "rng",
)


def read_td3_checkpoint(path: str | Path) -> dict:
    """The raw checkpoint dict of a TD3 run, checked field by field."""
    return read_checkpoint(path, "TD3", FIELDS)


@dataclass(frozen=True)
class ContinuousPolicy:
    """A TD3 checkpoint's deterministic ``actor`` (eval mode; actions normalised to ``[-1, 1]``),
    the ``ranges`` its actions map onto, the ``state`` it reads (``tuner.state``) and its
    ``decision_period`` (control steps per decision)."""

    actor: Actor
    ranges: ParamRanges
    state: str
    decision_period: int


def load_param_actor(path: str | Path, device: str | torch.device = "cpu") -> ContinuousPolicy:
    """The policy of a TD3 checkpoint (:class:`ContinuousPolicy`); errors name file and field."""
    state = read_td3_checkpoint(path)
    tuner = state["tuner"] or {}
    if "param_ranges" not in tuner:
        raise CheckpointError(f"{path}: field 'tuner' has no 'param_ranges'")
    ranges = param_ranges_from_config(tuner["param_ranges"], f"{path}: field 'tuner.param_ranges'")
    cfg = state["config"]
    actor = make_param_actor(
        state["shape"]["state_dim"],
        state["shape"]["action_dim"],
        tuple(cfg["hidden"]),
        cfg["activation"],
    )
    try:
        actor.load_state_dict(state["actor"])
    except (RuntimeError, KeyError, TypeError) as err:
        raise CheckpointError(f"{path}: field 'actor' does not fit the actor: {err}") from err
    return ContinuousPolicy(
        actor.to(device).eval(),
        ranges,
        str(tuner.get("state", "zhv")),
        int(tuner.get("decision_period", 1)),
    )
