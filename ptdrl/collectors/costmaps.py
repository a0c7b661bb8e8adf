"""Reading a collected dataset's cost-maps for the world model (the VAE trains on them, the
MDN-RNN stage encodes them)."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from ptdrl.collectors.dataset import DATA, META, load_dataset
from ptdrl.modules.vae import COSTMAP_SCALE


def open_dataset(path: str | Path) -> TensorDictBase:
    """The rows ``[N]`` (memory-mapped) at ``path``: a collector folder (``meta.json`` +
    ``data/``, see :mod:`ptdrl.collectors.dataset`) or a bare memory-mapped TensorDict. Errors
    name the path."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no dataset folder (run experiments/collect.py)")
    try:
        if (path / META).is_file() and (path / DATA).is_dir():
            return load_dataset(path)
        return TensorDict.load_memmap(path)
    except Exception as err:
        raise ValueError(f"{path}: not a readable memory-mapped dataset ({err})") from err


def load_costmap_dataset(path: str | Path, size: int | None = None) -> TensorDictBase:
    """The dataset at ``path`` (:func:`open_dataset`), checked for what the VAE reads:
    ``costmap`` ``[N, 1, size, size]`` (uint8 0-100, or float 0-1; any square size if ``size``
    is ``None``) and ``episode`` ``[N]``. Errors name the path and the field."""
    path = Path(path)
    data = open_dataset(path)
    for key in ("costmap", "episode"):
        if key not in data.keys():
            raise ValueError(
                f"{path}: the dataset has no field '{key}' (has {sorted(data.keys())})"
            )
    costmap, episode = data.get("costmap"), data.get("episode")
    side = size if size is not None else (costmap.shape[-1] if costmap.dim() == 4 else -1)
    if costmap.dim() != 4 or tuple(costmap.shape[1:]) != (1, side, side):
        want = f"[N, 1, {size}, {size}]" if size is not None else "[N, 1, S, S]"
        raise ValueError(f"{path}: field 'costmap' must be {want}, got {list(costmap.shape)}")
    if episode.shape != costmap.shape[:1] or episode.dtype.is_floating_point:
        raise ValueError(
            f"{path}: field 'episode' must be integer [N], got {episode.dtype} {list(episode.shape)}"
        )
    if costmap.shape[0] == 0:
        raise ValueError(f"{path}: the dataset has no rows")
    if costmap.dtype == torch.uint8:
        top = int(costmap.max())
        if top > COSTMAP_SCALE:
            raise ValueError(
                f"{path}: field 'costmap' has values up to {top}; expected ROS's 0-100 "
                "(unknown cells, -1, must be mapped to a cost before saving)"
            )
    elif costmap.dtype.is_floating_point:
        lo, hi = float(costmap.min()), float(costmap.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(f"{path}: float field 'costmap' must lie in [0, 1], got [{lo}, {hi}]")
    else:
        raise ValueError(
            f"{path}: field 'costmap' must be uint8 (0-100) or float, got {costmap.dtype}"
        )
    return data
