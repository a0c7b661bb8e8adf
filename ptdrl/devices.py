"""The torch device a config names, checked where it is read: one clear error naming the key
for a name torch does not know or a device this machine does not have, instead of a CUDA
driver error deep in a stage (or a checkpoint "not readable" because it was mapped there)."""

from __future__ import annotations

import torch


def resolve_device(
    name: str | torch.device, key: str = "device", auto: bool = True
) -> torch.device:
    """``name`` as a ``torch.device`` (with ``auto``, ``"auto"`` is CUDA if available, else the
    CPU); a ``ValueError`` naming the config ``key`` for an unknown name, CUDA without a CUDA
    device, or a CUDA index beyond the machine's devices."""
    if auto and isinstance(name, str) and name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"config '{key}': {name!r} is not a torch device ({err})") from err
    if device.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ValueError(f"config '{key}': {name!r}, but this machine has no CUDA device")
        if device.index is not None and device.index >= count:
            raise ValueError(f"config '{key}': {name!r}, but this machine has {count} CUDA devices")
    return device
