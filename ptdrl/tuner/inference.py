"""The trained tuner outside the simulator: load a finished run, feed it cost-maps and velocities,
get parameter sets (what a robot's node calls at the planner rate).

    tuner = Tuner.load("outputs/pipeline/<date>")         # or Tuner.load(vae=..., mdnrnn=..., ddqn=...)
    tuner.reset()                                          # a new route
    choice = tuner.step(costmap, velocity)                 # the first call of a route
    choice = tuner.step(costmap, velocity, cmd_vel)        # then: the twist sent since the last call
    choice.name, choice.params["max_vel_x"]

It runs the recurrence the simulator's ``WorldModelTransform`` runs (``z_t`` = the VAE mean of the
cost-map, ``h_t`` the MDN-RNN memory after ``[z_{t-1}, cmd_vel_{t-1}, inflation_radius of the set
chosen at t-1]``, ``state = [z, h, v]`` or the run's ``tuner.state``) and the greedy Q-network.
Everything comes from the checkpoints: the DDQN checkpoint's ``tuner`` record holds the sets (names
and values, in action order), the state, the encoder's precision and the cost-map geometry the
VAE was trained on; a checkpoint from an older run says what it lacks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from ptdrl.devices import resolve_device
from ptdrl.modules.mdnrnn import action_features
from ptdrl.modules.vae import costmap_to_unit
from ptdrl.params import INFLATION_RADIUS, PARAM_NAMES, parameter_sets_from_config
from ptdrl.policies.learned import (
    CHECKPOINT,
    CheckpointError,
    load_q_ensemble,
    read_ddqn_checkpoint,
)
from ptdrl.tuner.env import load_world_model

TUNER_FIELDS = ("state", "encoder_bf16", "param_sets", "costmap")


@dataclass(frozen=True)
class Choice:
    """The chosen parameter set: its ``index`` (action), ``name`` and ``params`` (the 8 DWA /
    inflation values by name), and the Q-values of all sets."""

    index: int
    name: str
    params: dict[str, float]
    q_values: tuple[float, ...]


def tuner_record(cfg: Mapping[str, Any], state: str, encoder_bf16: bool) -> dict[str, Any]:
    """What a DDQN checkpoint stores for :class:`Tuner` (from the run's resolved config): the
    state kind, the decision period (control steps per decision), the encoder's precision, the
    parameter sets in action order and the cost-map geometry (window cells, resolution m,
    observation cells)."""
    sets = parameter_sets_from_config(cfg["params"])
    return {
        "state": state,
        "decision_period": int(cfg["tuner"]["decision_period"]),
        "encoder_bf16": bool(encoder_bf16),
        "param_sets": {"names": list(sets.names), "table": sets.table.tolist()},
        "costmap": {
            "size_cells": int(cfg["costmap"]["size_cells"]),
            "resolution": float(cfg["costmap"]["resolution"]),
            "observation_size": int(cfg["env"]["episode"]["observation_size"]),
        },
    }


class Tuner:
    """The greedy tuner with its own recurrent state (see the module). Batch of one robot."""

    def __init__(self, world_model, actor, record: Mapping[str, Any], device: str = "cpu"):
        self.world_model, self.actor, self.device = world_model, actor, torch.device(device)
        self.names = tuple(record["param_sets"]["names"])
        self.table = torch.tensor(record["param_sets"]["table"], dtype=torch.float32)
        self.costmap_geometry = dict(record["costmap"])
        self.state_kind = str(record["state"])
        self.decision_period = int(record.get("decision_period", 1))  # (older records: 10 Hz)
        self.trained_encoder_bf16 = bool(record.get("encoder_bf16", False))
        if self.state_kind == "oracle":
            raise ValueError("an oracle-state policy needs the simulator's ground truth")
        if self.state_kind == "scan":
            raise ValueError(
                "a scan-state policy (an ablation) reads the lidar, not the cost-map: the "
                "deployable tuner feeds cost-maps; deploy a zhv or zv run"
            )
        self.reset()

    @classmethod
    def load(
        cls,
        run: str | Path | None = None,
        *,
        vae: str | Path | None = None,
        mdnrnn: str | Path | None = None,
        ddqn: str | Path | None = None,
        ensemble: Sequence[str | Path] = (),
        device: str = "cpu",
        encoder_bf16: bool | None = None,
    ) -> Tuner:
        """From a finished pipeline run folder (its ``vae``, ``mdnrnn`` and ``ddqn`` stage links)
        or from the three checkpoint files. ``ensemble``: more DDQN checkpoints, other training
        seeds on the same world model with the same sets, state and decision period (their
        ``tuner`` records must equal the first's): the tuner then acts on the mean of all their
        Q-values (:class:`~ptdrl.policies.learned.EnsembleQPolicy`; over 5 configurations of 3
        seeds it scored +45 above its members' mean, docs/results/2026-12-24_ensemble).
        ``encoder_bf16``: run the VAE encoder under bf16 autocast or not (None: as in training,
        the checkpoint's record; the weights are fp32 either way). ``device``: checked before
        any file is read (``ValueError`` for a device this machine lacks)."""
        device = str(resolve_device(device, "device"))
        if run is not None:
            run = Path(run)
            vae = vae or run / "vae" / "vae.pt"
            mdnrnn = mdnrnn or run / "mdnrnn" / "mdnrnn.pt"
            ddqn = ddqn or run / "ddqn" / CHECKPOINT
        if not (vae and mdnrnn and ddqn):
            raise ValueError("Tuner.load needs a run folder or the vae, mdnrnn and ddqn files")
        record = read_ddqn_checkpoint(ddqn).get("tuner") or {}
        missing = [k for k in TUNER_FIELDS if k not in record]
        if missing:
            raise CheckpointError(
                f"{ddqn}: field 'tuner' lacks {missing} (a checkpoint from before the inference "
                "API): retrain the ddqn stage to deploy it"
            )
        for path in ensemble:
            other = read_ddqn_checkpoint(path).get("tuner") or {}
            differs = [k for k in sorted(set(record) | set(other)) if other.get(k) != record.get(k)]
            if differs:
                raise CheckpointError(
                    f"{path}: field 'tuner' differs from {ddqn}'s in {differs}: the members of "
                    "an ensemble choose among the same sets from the same state"
                )
        bf16 = record["encoder_bf16"] if encoder_bf16 is None else bool(encoder_bf16)
        wm = load_world_model(vae, mdnrnn, device, False, bf16, record["state"])
        num_sets = len(record["param_sets"]["names"])
        actor = load_q_ensemble([ddqn, *ensemble], device, wm.state_dim, num_sets)
        return cls(wm, actor, record, device)

    def reset(self) -> None:
        """Forget the route: the memory starts again at zero."""
        hidden = self.world_model.hidden
        self.h = torch.zeros(1, hidden, device=self.device)
        self.c = torch.zeros(1, hidden, device=self.device)
        self.z: torch.Tensor | None = None
        self.last: int | None = None
        self.calls = 0  # since the reset: a new set every decision_period calls

    @torch.no_grad()
    def step(
        self,
        costmap: np.ndarray | torch.Tensor,
        velocity: tuple[float, float] | np.ndarray | torch.Tensor,
        cmd_vel: tuple[float, float] | np.ndarray | torch.Tensor | None = None,
    ) -> Choice:
        """The set for now (a new choice every ``decision_period`` calls since :meth:`reset`, the
        run's ``tuner.decision_period``, 1 for the paper's 10 Hz; the last one held in between,
        its Q-values those of now). ``costmap [S, S]``: ROS OccupancyGrid values (0-100, -1 unknown is
        read as 0), the training window's size and resolution, rows bottom-up as
        ``OccupancyGrid.data``; ``velocity`` (v m/s, ω rad/s) measured; ``cmd_vel`` (v, ω) the
        twist sent to the base since the last call (required after the first call of a route)."""
        grid = self._grid(costmap)
        v = torch.as_tensor(np.asarray(velocity, dtype=np.float32), device=self.device)
        if v.shape != (2,) or not bool(torch.isfinite(v).all()):
            raise ValueError(f"velocity must be 2 finite numbers (v, ω), got {velocity!r}")
        if self.z is not None:
            if cmd_vel is None:
                raise ValueError("cmd_vel (the twist sent since the last call) is required")
            cmd = torch.as_tensor(np.asarray(cmd_vel, dtype=np.float32), device=self.device)
            if cmd.shape != (2,) or not bool(torch.isfinite(cmd).all()):
                raise ValueError(f"cmd_vel must be 2 finite numbers (v, ω), got {cmd_vel!r}")
            infl = self.table[self.last, INFLATION_RADIUS].reshape(1, 1).to(self.device)
            a = action_features(cmd[None], infl)
            _, _, _, (self.h, self.c) = self.world_model.mdnrnn.step(self.z, a, (self.h, self.c))
        x = costmap_to_unit(grid[None, None])
        with torch.autocast(x.device.type, torch.bfloat16, enabled=self.world_model.encoder_bf16):
            self.z = self.world_model.vae.encode(x)[0].float()
        parts = [self.z, self.h, v[None]] if self.state_kind == "zhv" else [self.z, v[None]]
        td = TensorDict(state=torch.cat(parts, -1), batch_size=[1])
        q = self.actor(td)["action_value"][0]
        decide = self.calls % self.decision_period == 0
        self.calls += 1
        index = int(q.argmax()) if decide or self.last is None else self.last
        self.last = index
        values = self.table[index].tolist()
        return Choice(
            index, self.names[index], dict(zip(PARAM_NAMES, values, strict=True)), tuple(q.tolist())
        )

    def _grid(self, costmap: np.ndarray | torch.Tensor) -> torch.Tensor:
        """The cost-map as the VAE's uint8 0-100 input, zero-padded as the simulator does."""
        g = self.costmap_geometry
        s, size = g["size_cells"], g["observation_size"]
        array = np.asarray(costmap)
        if array.dtype.kind not in "iuf":  # (bool, complex, object, strings)
            raise ValueError(
                f"costmap must hold OccupancyGrid's integers -1 (unknown) or 0-100, got an array "
                f"of {array.dtype}"
            )
        if array.shape != (s, s):
            raise ValueError(
                f"costmap must be {s} x {s} cells at {g['resolution']} m (the training window), "
                f"got shape {tuple(array.shape)}"
            )
        x = array.astype(np.float64)  # (exact for -1..100 of any dtype: checked before a cast)
        if not np.isfinite(x).all() or not (x == np.round(x)).all():
            raise ValueError(
                "costmap values must be integers (OccupancyGrid's -1 or 0-100), got non-finite "
                "or fractional values (a map scaled to 0-1?)"
            )
        if (x > 100).any() or (x < -1).any():
            raise ValueError("costmap values must be OccupancyGrid's -1 (unknown) or 0-100")
        grid = torch.as_tensor(np.maximum(x, 0).astype(np.uint8)).to(self.device)
        lo = (size - s) // 2
        if size > s:
            grid = torch.nn.functional.pad(grid, (lo, size - s - lo, lo, size - s - lo))
        return grid
