"""Stage vae: the ConvVAE of the world model on the collected cost-maps
(:func:`ptdrl.training.vae.train_vae`; writes ``vae.pt``, metrics and figures)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ptdrl.stages import artifact
from ptdrl.stages.collect import DATASET
from ptdrl.threads import use_threads
from ptdrl.training.loop import check_logger
from ptdrl.training.vae import VAEConfig, check_config, train_vae

NAME = "vae"
INPUTS = ("collect",)


def check(cfg: Mapping[str, Any]) -> VAEConfig:
    """The bound ``vae`` section (errors name the key), before anything runs."""
    bound = check_config(cfg[NAME])
    check_logger(bound.logger, f"{NAME}.logger")
    if bound.num_threads < 1:
        raise ValueError(f"config '{NAME}.num_threads': must be >= 1, got {bound.num_threads}")
    return bound


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Train on ``inputs['collect']``'s dataset; returns the held-out metrics (scalars)."""
    c = cfg[NAME]
    bound = check(cfg)
    use_threads(bound.num_threads, bound.follow_load, NAME)
    data = artifact(inputs, "collect", DATASET)
    metrics = train_vae(dict(c) | {"data": str(data), "progress": bool(cfg["progress"])}, out_dir)
    return {k: v for k, v in metrics.items() if isinstance(v, int | float | str)}
