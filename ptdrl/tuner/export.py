"""The tuner as one exportable step: VAE encoder + MDN-RNN cell + Q-network, with the recurrent
state as explicit inputs and outputs, for ``torch.export`` (``.pt2``) and ONNX (the ``onnx``
extra; runs in onnxruntime without this package).

    python -m ptdrl.tuner.export <run folder> <out dir>     # tuner.pt2, tuner.onnx, tuner.json

Inputs (batch 1, float32): ``costmap [1, 1, O, O]`` (the observation, 0-1: OccupancyGrid / 100,
the training window of ``S`` cells zero-padded to ``O`` cells, centred: it starts at row and
column ``(O - S) // 2``, as :class:`~ptdrl.tuner.inference.Tuner` pads it), ``velocity [1, 2]`` (v, ω measured),
``cmd_vel [1, 2]`` (the twist sent since the last call), ``inflation [1, 1]`` (the inflation
radius of the set chosen at the last call), ``z [1, L]``, ``h [1, H]``, ``c [1, H]`` (the
outputs of the last call), ``started [1, 1]`` (0 at a route's first call, when ``z``, ``h``, ``c``
are zeros, else 1). Outputs: ``q [1, N]`` (argmax: the set), ``z``, ``h``, ``c`` for the next
call. ``tuner.json`` lists the sets (names and values in action order) and the geometry.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch
from torch import nn

from ptdrl.policies.learned import EnsembleQPolicy
from ptdrl.tuner.inference import Tuner


class TunerStep(nn.Module):
    """One step of :class:`~ptdrl.tuner.inference.Tuner` as a pure function (see the module)."""

    def __init__(self, tuner: Tuner) -> None:
        super().__init__()
        if tuner.world_model.encoder_bf16:  # (the exported graph is fp32, as the weights are)
            raise ValueError(
                "the exported step runs the encoder in fp32: load the tuner with "
                "Tuner.load(..., encoder_bf16=False) (python -m ptdrl.tuner.export does)"
            )
        self.vae, self.mdnrnn = tuner.world_model.vae, tuner.world_model.mdnrnn
        # the MLPs under TorchRL's QValueActors (an ensemble: its members', their Q-values averaged)
        members = tuner.actor.actors if isinstance(tuner.actor, EnsembleQPolicy) else [tuner.actor]
        self.qnets = nn.ModuleList(actor[0].module for actor in members)
        self.memory = tuner.state_kind == "zhv"

    def forward(
        self,
        costmap: torch.Tensor,
        velocity: torch.Tensor,
        cmd_vel: torch.Tensor,
        inflation: torch.Tensor,
        z: torch.Tensor,
        h: torch.Tensor,
        c: torch.Tensor,
        started: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        a = torch.cat([cmd_vel, inflation], -1)
        _, _, _, (h1, c1) = self.mdnrnn.step(z, a, (h, c))
        h = started * h1 + (1 - started) * h
        c = started * c1 + (1 - started) * c
        z_new = self.vae.encode(costmap)[0]
        parts = [z_new, h, velocity] if self.memory else [z_new, velocity]
        state = torch.cat(parts, -1)
        q = torch.stack([qnet(state) for qnet in self.qnets]).mean(0)
        return q, z_new, h, c


def example_inputs(tuner: Tuner) -> tuple[torch.Tensor, ...]:
    """Zero inputs of the right shapes (a route's first call)."""
    size = tuner.costmap_geometry["observation_size"]
    latent, hidden = tuner.world_model.latent_dim, tuner.world_model.hidden
    return (
        torch.zeros(1, 1, size, size),
        torch.zeros(1, 2),
        torch.zeros(1, 2),
        torch.zeros(1, 1),
        torch.zeros(1, latent),
        torch.zeros(1, hidden),
        torch.zeros(1, hidden),
        torch.zeros(1, 1),
    )


INPUT_NAMES = ("costmap", "velocity", "cmd_vel", "inflation", "z", "h", "c", "started")
OUTPUT_NAMES = ("q", "z_next", "h_next", "c_next")


def export(tuner: Tuner, out_dir: str | Path, onnx: bool = True) -> dict[str, Path]:
    """Write ``tuner.pt2`` (torch.export), ``tuner.json`` and, with ``onnx``, ``tuner.onnx``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    step = TunerStep(tuner).eval()
    inputs = example_inputs(tuner)
    paths = {"pt2": out / "tuner.pt2", "json": out / "tuner.json"}
    with torch.no_grad():
        program = torch.export.export(step, inputs)
    torch.export.save(program, paths["pt2"])
    meta = {
        "inputs": list(INPUT_NAMES),
        "outputs": list(OUTPUT_NAMES),
        "sets": {"names": list(tuner.names), "table": tuner.table.tolist()},
        "costmap": tuner.costmap_geometry,
        "state": tuner.state_kind,
        "decision_period": tuner.decision_period,  # the caller holds the set between decisions
        "encoder_bf16_in_training": tuner.trained_encoder_bf16,  # the export's is fp32
    }
    paths["json"].write_text(json.dumps(meta, indent=1))
    if onnx:
        try:
            import onnx as _onnx  # noqa: F401  (the optional extra)
        except ImportError as err:
            raise ImportError("ONNX export needs the extra: pip install -e '.[onnx]'") from err
        paths["onnx"] = out / "tuner.onnx"
        with torch.no_grad():
            torch.onnx.export(
                step,
                inputs,
                str(paths["onnx"]),
                input_names=list(INPUT_NAMES),
                output_names=list(OUTPUT_NAMES),
                dynamo=True,
            )
    return paths


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit("usage: python -m ptdrl.tuner.export <run folder> <out dir>")
    # fp32 whatever the training's autocast: the weights are fp32, and ONNX runtimes and the
    # robot's CPU need not have bf16 (tuner.json records the training's precision)
    for kind, path in export(Tuner.load(sys.argv[1], encoder_bf16=False), sys.argv[2]).items():
        print(f"{kind}: {path}")
