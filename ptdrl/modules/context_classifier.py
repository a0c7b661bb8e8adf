"""APPLD's context classifier: lidar scan -> navigation context (``open``, ``corridor``,
``curve``, ``obstacles``; see :mod:`ptdrl.envs.contexts`).

An MLP over the normalised ranges. The reference used ``720 -> 128 -> 32 -> 4`` on a 720-beam
lidar; the default here is ``360 -> 128 -> 32 -> 4`` for the 360-beam LDS (``conf/lidar/lds.yaml``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from ptdrl.modules.checkpoint import build_model, read_checkpoint, save_model


class ContextClassifier(nn.Module):
    """MLP ``scan [..., num_beams]`` (m) -> context logits ``[..., num_contexts]``.

    Args:
        num_beams: ranges per scan.
        hidden: widths of the hidden layers (ReLU).
        num_contexts: number of classes (4: ``ptdrl.envs.contexts.CONTEXTS``).
        max_range: lidar max range (m); inputs are ``clamp(scan / max_range, 0, 1)``.
    """

    def __init__(
        self,
        num_beams: int = 360,
        hidden: Sequence[int] = (128, 32),
        num_contexts: int = 4,
        max_range: float = 3.5,
    ) -> None:
        super().__init__()
        hidden = tuple(int(h) for h in hidden)
        if num_beams < 1 or num_contexts < 2 or any(h < 1 for h in hidden):
            raise ValueError(
                f"ContextClassifier: need num_beams >= 1, num_contexts >= 2 and positive hidden "
                f"widths, got {num_beams}, {num_contexts}, {list(hidden)}"
            )
        if not max_range > 0:
            raise ValueError(f"ContextClassifier: max_range must be > 0 m, got {max_range}")
        self.num_beams, self.hidden = int(num_beams), hidden
        self.num_contexts, self.max_range = int(num_contexts), float(max_range)
        layers: list[nn.Module] = []
        prev = self.num_beams
        for width in hidden:
            layers += [nn.Linear(prev, width), nn.ReLU()]
            prev = width
        layers.append(nn.Linear(prev, self.num_contexts))
        self.net = nn.Sequential(*layers)

    def config(self) -> dict:
        """Constructor arguments (stored with checkpoints)."""
        return {
            "num_beams": self.num_beams,
            "hidden": list(self.hidden),
            "num_contexts": self.num_contexts,
            "max_range": self.max_range,
        }

    def forward(self, scan: torch.Tensor) -> torch.Tensor:
        """``scan [..., num_beams]`` ranges (m) -> logits ``[..., num_contexts]``."""
        if scan.shape[-1:] != (self.num_beams,):
            raise ValueError(
                f"ContextClassifier: expected scans [..., {self.num_beams}], got {list(scan.shape)}"
            )
        return self.net((scan.float() / self.max_range).clamp(0.0, 1.0))

    @torch.no_grad()
    def predict(self, scan: torch.Tensor) -> torch.Tensor:
        """``scan [..., num_beams]`` (m) -> context index ``[...]`` (int64)."""
        return self(scan).argmax(-1)


def save_context_classifier(
    model: ContextClassifier, path: str | Path, extra: dict | None = None
) -> None:
    """Write ``{"config", "state_dict", **extra}`` to ``path`` atomically; ``extra`` must hold only
    plain Python values and tensors (read back with ``weights_only=True``)."""
    save_model(model, path, extra)


def read_context_classifier_checkpoint(
    path: str | Path, map_location: str | torch.device = "cpu"
) -> dict:
    """The checkpoint dict of :func:`save_context_classifier` (errors name file and field)."""
    return read_checkpoint(path, "context classifier", map_location)


def load_context_classifier(
    path: str | Path, map_location: str | torch.device = "cpu"
) -> ContextClassifier:
    """A :class:`ContextClassifier` from :func:`save_context_classifier`, in eval mode. A missing
    or corrupt file, or weights that do not fit the config, raise an error naming the file."""
    ckpt = read_context_classifier_checkpoint(path, map_location)
    return build_model(ContextClassifier, ckpt, path, "context classifier").to(map_location)
