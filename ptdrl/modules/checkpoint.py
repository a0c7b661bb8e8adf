"""Model checkpoints ``{"config", "state_dict", **extra}``: atomic writes, loads that name the file."""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

import torch
from torch import nn

from ptdrl.io import atomic_torch_save

M = TypeVar("M", bound=nn.Module)


def save_model(model: nn.Module, path: str | Path, extra: dict | None = None) -> None:
    """Write ``{"config": model.config(), "state_dict", **extra}`` atomically (:mod:`ptdrl.io`)."""
    atomic_torch_save(
        {"config": model.config(), "state_dict": model.state_dict(), **(extra or {})}, path
    )


def read_checkpoint(path: str | Path, what: str, map_location: str | torch.device = "cpu") -> dict:
    """The checkpoint dict, checked for its ``config`` and ``state_dict`` fields. Raises
    ``FileNotFoundError`` / ``ValueError`` naming the file (``what``: e.g. "VAE")."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such {what} checkpoint")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:
        raise ValueError(f"{path}: not a readable {what} checkpoint ({err})") from err
    if not isinstance(ckpt, dict):
        raise ValueError(f"{path}: a {what} checkpoint is a dict, got {type(ckpt).__name__}")
    for field in ("config", "state_dict"):
        if field not in ckpt:
            raise ValueError(f"{path}: {what} checkpoint has no field '{field}'")
    if not isinstance(ckpt["config"], dict):
        raise ValueError(f"{path}: field 'config' of the {what} checkpoint must be a dict")
    return ckpt


def build_model(cls: type[M], ckpt: dict, path: str | Path, what: str) -> M:
    """``cls(**config)`` with the checkpoint's weights, in eval mode; errors name file and field."""
    try:
        model = cls(**ckpt["config"])
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"{path}: invalid field 'config' of the {what} checkpoint ({err})"
        ) from err
    try:
        model.load_state_dict(ckpt["state_dict"])
    except (RuntimeError, TypeError, AttributeError) as err:
        raise ValueError(f"{path}: field 'state_dict' does not fit the {what}: {err}") from err
    return model.eval()
