"""Stage appld: APPLD's context classifier — labelled lidar scans collected in NavEnv under
random switching, then a scan -> context MLP (:mod:`ptdrl.training.context_classifier`; writes
``context_classifier.pt``, ``context_data/``, metrics and the confusion matrix)."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ptdrl.collectors.contexts import collect_context_data
from ptdrl.config import bind
from ptdrl.envs.factory import check_nav_config
from ptdrl.threads import use_threads
from ptdrl.training.context_classifier import (
    ClassifierModelConfig,
    ClassifierTrainConfig,
    train_context_classifier,
)
from ptdrl.training.metrics import format_confusion

log = logging.getLogger(__name__)

NAME = "appld"
INPUTS: tuple[str, ...] = ()
CONTEXT_DATA = "context_data"


@dataclass(frozen=True)
class AppldConfig:
    """The ``appld`` section (``conf/stage/appld.yaml``)."""

    total_frames: int  # labelled control steps to collect
    batch_size: int  # parallel envs
    min_hold: int  # the collection policy holds a random set U{min_hold..max_hold} steps
    max_hold: int
    seed: int
    num_threads: int  # torch intra-op threads (with follow_load: at most)
    follow_load: bool  # fewer threads while other processes keep cores busy (ptdrl/threads.py)
    model: ClassifierModelConfig
    train: ClassifierTrainConfig

    def __post_init__(self) -> None:
        keys = ("total_frames", "batch_size", "min_hold", "num_threads")
        bad = [k for k in keys if getattr(self, k) < 1]
        if bad or self.max_hold < self.min_hold:
            raise ValueError(f"config 'appld': {bad or ['max_hold']} out of range in {self}")


def check(cfg: Mapping[str, Any]) -> AppldConfig:
    """The bound ``appld`` section (errors name the key), before anything runs."""
    check_nav_config(cfg)
    return bind(AppldConfig, cfg[NAME], NAME)


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Returns the held-out accuracy figures (scalars)."""
    c, section = check(cfg), cfg[NAME]
    use_threads(c.num_threads, c.follow_load, NAME)
    progress = bool(cfg["progress"])
    data = collect_context_data(
        cfg, c.total_frames, c.batch_size, c.seed, c.min_hold, c.max_hold, progress=progress
    )
    data.memmap(Path(out_dir) / CONTEXT_DATA)
    res = train_context_classifier(
        dict(section) | {"lidar": cfg["lidar"], "progress": progress}, data, out_dir
    )
    log.info(
        f"held-out accuracy {res['val_accuracy']:.3f} (balanced "
        f"{res['val_balanced_accuracy']:.3f}; majority class '{res['majority_class']}': "
        f"{res['majority_baseline_accuracy']:.3f}) on {res['n_val']} scans from "
        f"{res['n_val_episodes']} episodes, best epoch {res['best_epoch']}"
    )
    log.info(format_confusion(torch.tensor(res["confusion_matrix"]), tuple(res["contexts"])))
    return {k: v for k, v in res.items() if isinstance(v, int | float | str)}
