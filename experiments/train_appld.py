"""APPLD baseline: collect labelled lidar scans in NavEnv and train the context classifier.

    python experiments/train_appld.py
    python experiments/train_appld.py total_frames=4000 crowd.num_humans=20 train.epochs=15

Options (``conf/train_appld.yaml`` = ``conf/nav.yaml`` + ``conf/stage/appld.yaml``): the
collection (``total_frames``, ``batch_size`` envs, ``min_hold``/``max_hold``, ``seed``), the
model (``model.hidden``; inputs ``lidar.num_beams``, normalised by ``lidar.max_range``) and the
training (``train.*``). Writes to the Hydra run folder: ``context_data/`` (the scans, a
memory-mapped TensorDict: ``TensorDict.load_memmap``), ``context_classifier.pt``,
``results.json``, ``confusion.png``, ``metrics.csv`` (see
:mod:`ptdrl.training.context_classifier`). Prints the held-out accuracy and confusion matrix.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from ptdrl.training.context_classifier import (
    collect_context_data,
    format_confusion,
    train_context_classifier,
)


@hydra.main(version_base=None, config_path="../conf", config_name="train_appld")
def main(cfg: DictConfig) -> None:
    c = OmegaConf.to_container(cfg, resolve=True)
    torch.set_num_threads(int(c.get("num_threads", 1)))
    if c["map"].get("path"):
        c["map"]["path"] = to_absolute_path(c["map"]["path"])
    out = Path(HydraConfig.get().runtime.output_dir)
    progress = bool(c.get("progress", True))
    data = collect_context_data(
        c,
        int(c["total_frames"]),
        int(c["batch_size"]),
        int(c["seed"]),
        int(c["min_hold"]),
        int(c["max_hold"]),
        progress=progress,
    )
    data.memmap(out / "context_data")
    result = train_context_classifier(c, data, out)
    print(
        f"held-out accuracy {result['val_accuracy']:.3f} (balanced {result['val_balanced_accuracy']:.3f}; "
        f"majority class '{result['majority_class']}': {result['majority_baseline_accuracy']:.3f}) "
        f"on {result['n_val']} scans from {result['n_val_episodes']} episodes, best epoch "
        f"{result['best_epoch']}"
    )
    print(format_confusion(torch.tensor(result["confusion_matrix"]), tuple(result["contexts"])))
    print(f"wrote {out.resolve()}")


if __name__ == "__main__":
    main()
