"""APPLD's context classifier: train on labelled lidar scans, report.

    python experiments/appld.py [appld.total_frames=8000] [appld.train.epochs=30]

:func:`ptdrl.collectors.contexts.collect_context_data` drives NavEnv with random parameter
switching and keeps, per control step, the scan and the simulator's ground-truth context
(:mod:`ptdrl.envs.contexts`). :func:`train_context_classifier` fits a
:class:`~ptdrl.modules.context_classifier.ContextClassifier` with cross-entropy on an
episode-level split and writes to its output folder:

* ``context_classifier.pt``: the best epoch by held-out accuracy (``config``, ``state_dict``,
  ``train_config``, ``epoch``, ``val_accuracy``, ``contexts``, ``val_episodes``);
* ``results.json``: held-out accuracy, balanced accuracy, per-class recall and precision, the
  confusion matrix (counts, rows = true context, columns = predicted), class frequencies, the
  majority-class baseline (the training set's most frequent context, scored on the held-out
  rows), sizes;
* ``confusion.png``: the held-out confusion matrix (colours row-normalised, cells annotated);
* ``metrics.csv``: one row per epoch (epoch 0: the untrained model).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase

from ptdrl import threads
from ptdrl.collectors.contexts import check_context_data
from ptdrl.collectors.splits import split_by_episode
from ptdrl.config import bind
from ptdrl.envs.contexts import CONTEXTS
from ptdrl.io import atomic_write_json
from ptdrl.modules.context_classifier import (
    ContextClassifier,
    load_context_classifier,
    save_context_classifier,
)
from ptdrl.training.loop import EarlyStopping, MetricsCSV, fit
from ptdrl.training.metrics import classification_summary, confusion_matrix
from ptdrl.training.plots import plot_confusion

CHECKPOINT = "context_classifier.pt"
RESULTS = "results.json"
METRICS = (
    "epoch",
    "train_loss",
    "train_accuracy",
    "val_loss",
    "val_accuracy",
    "val_balanced_accuracy",
    "seconds",
)


@dataclass(frozen=True)
class ClassifierTrainConfig:
    """``appld.train``: Adam on the labelled scans, the best epoch by held-out accuracy."""

    epochs: int
    batch_size: int  # scans per Adam step
    lr: float
    val_fraction: float  # held-out fraction of the episode ids
    class_weighted: bool  # cross-entropy weighted by inverse class frequency
    seed: int

    def __post_init__(self) -> None:
        if not 0 < self.val_fraction < 1:
            raise ValueError(f"appld.train.val_fraction must be in (0, 1), got {self.val_fraction}")
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ValueError(
                f"context classifier config: need train.epochs >= 1, train.batch_size >= 1 and "
                f"train.lr > 0, got {self.epochs}, {self.batch_size}, {self.lr}"
            )


@dataclass(frozen=True)
class ClassifierModelConfig:
    """``appld.model``: :class:`~ptdrl.modules.context_classifier.ContextClassifier`."""

    hidden: tuple[int, ...]  # hidden widths (inputs: lidar.num_beams)

    def __post_init__(self) -> None:
        if any(width < 1 for width in self.hidden):
            raise ValueError(f"appld.model.hidden widths must be >= 1, got {list(self.hidden)}")


_EVAL_BATCH = 4096


# ----------------------------------------------------------------------------- training


def _class_weights(counts: torch.Tensor) -> torch.Tensor:
    """Inverse-frequency weights ``N / (C_present * n_c)`` (1 on average over the rows); 0 for
    classes absent from the training set."""
    present = counts > 0
    n, c = counts.sum().double(), present.sum().double()
    weights = torch.where(present, n / (c * counts.double().clamp_min(1)), 0.0)
    return weights.float()


@torch.no_grad()
def _evaluate(
    model: ContextClassifier,
    scan: torch.Tensor,
    context: torch.Tensor,
    weights: torch.Tensor | None,
) -> tuple[float, torch.Tensor]:
    """``(loss, predictions [n])``: the training objective (mean CE, weighted as in training)
    and the argmax predictions on ``scan [n, beams]``."""
    model.eval()
    logits = torch.cat([model(scan[i : i + _EVAL_BATCH]) for i in range(0, len(scan), _EVAL_BATCH)])
    loss = F.cross_entropy(logits, context, weight=weights)
    return float(loss), logits.argmax(-1)


def _model_kwargs(cfg: Mapping[str, Any], num_beams: int) -> dict[str, Any]:
    model = dict(cfg.get("model") or {})
    lidar = cfg.get("lidar") or {}
    return {
        "num_beams": num_beams,
        "hidden": tuple(model.get("hidden", (128, 32))),
        "num_contexts": len(CONTEXTS),
        "max_range": float(model.get("max_range", lidar.get("max_range", 3.5))),
    }


def train_context_classifier(
    cfg: Mapping[str, Any], data: TensorDictBase, out_dir: str | Path
) -> dict[str, Any]:
    """Train the context classifier on ``data`` (``scan [N, beams]`` m, ``context [N]``,
    ``episode [N]``) and write the files of the module docstring to ``out_dir``.

    ``cfg`` (``conf/stage/appld.yaml``, resolved): ``train`` (``epochs``, ``batch_size``, ``lr``
    (Adam), ``val_fraction`` of the episode ids held out (seeded; no episode in both sets),
    ``class_weighted`` (inverse-frequency CE weights from the training rows), ``seed``),
    ``model`` (``hidden``; ``max_range`` (m), else ``lidar.max_range``, else 3.5) and
    ``progress``. Returns the contents of ``results.json``."""
    tc = dict(cfg.get("train") or {})
    bind(ClassifierTrainConfig, tc, "appld.train")
    epochs, batch_size, lr = int(tc["epochs"]), int(tc["batch_size"]), float(tc["lr"])
    seed, progress = int(tc["seed"]), bool(cfg.get("progress", True))
    num_contexts = len(CONTEXTS)
    scan, context, episode = check_context_data(data, num_contexts)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    train_rows, val_rows = split_by_episode(episode, float(tc["val_fraction"]), seed)
    x_train, y_train = scan[train_rows], context[train_rows]
    x_val, y_val = scan[val_rows], context[val_rows]
    train_counts = torch.bincount(y_train, minlength=num_contexts)
    val_counts = torch.bincount(y_val, minlength=num_contexts)
    weights = _class_weights(train_counts) if tc.get("class_weighted", False) else None
    val_episodes = torch.unique(episode[val_rows]).tolist()

    torch.manual_seed(seed)
    model = ContextClassifier(**_model_kwargs(cfg, scan.shape[1]))
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    shuffle = torch.Generator().manual_seed(seed)

    def val_metrics() -> dict[str, float]:
        loss, pred = _evaluate(model, x_val, y_val, weights)
        s = classification_summary(confusion_matrix(y_val, pred, num_contexts))
        return {
            "val_loss": loss,
            "val_accuracy": s["accuracy"],
            "val_balanced_accuracy": s["balanced_accuracy"],
        }

    def train_epoch(epoch: int) -> dict[str, float]:
        threads.tick()
        model.train()
        loss_sum, hits = 0.0, 0
        for idx in torch.randperm(len(x_train), generator=shuffle).split(batch_size):
            logits = model(x_train[idx])
            loss = F.cross_entropy(logits, y_train[idx], weight=weights)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            loss_sum += float(loss.detach()) * len(idx)
            hits += int((logits.argmax(-1) == y_train[idx]).sum())
        return {"train_loss": loss_sum / len(x_train), "train_accuracy": hits / len(x_train)}

    def save_best(row: dict) -> None:
        extra = {
            "train_config": dict(cfg),
            "epoch": row["epoch"],
            "val_accuracy": row["val_accuracy"],
            "contexts": list(CONTEXTS),
            "val_episodes": val_episodes,
        }
        save_context_classifier(model, out / CHECKPOINT, extra=extra)

    run = fit(
        train_epoch,
        lambda epoch: val_metrics(),
        rounds=epochs,
        monitor="val_accuracy",
        stopper=EarlyStopping(mode="max"),  # no early stopping: the best epoch of all
        log=MetricsCSV(out / "metrics.csv", METRICS),
        on_best=save_best,
        initial=val_metrics,
        finite=("train_loss",),
        name="context classifier",
        postfix=lambda row, stopper: {
            "loss": f"{row['train_loss']:.3f}",
            "val_acc": f"{row['val_accuracy']:.3f}",
            "best": stopper.best_round,
        },
        progress=progress,
    )

    best = load_context_classifier(out / CHECKPOINT)
    _, pred = _evaluate(best, x_val, y_val, weights)
    conf = confusion_matrix(y_val, pred, num_contexts)
    s = classification_summary(conf)
    majority = int(train_counts.argmax())
    names = list(CONTEXTS)
    result = {
        "val_accuracy": s["accuracy"],
        "val_balanced_accuracy": s["balanced_accuracy"],
        "majority_class": names[majority],
        "majority_baseline_accuracy": float(val_counts[majority]) / len(y_val),
        "best_constant_accuracy": float(val_counts.max()) / len(y_val),  # oracle constant guess
        "per_class_recall": dict(zip(names, s["recall"], strict=True)),
        "per_class_precision": dict(zip(names, s["precision"], strict=True)),
        "confusion_matrix": conf.tolist(),
        "confusion_axes": "rows = true context, columns = predicted; order of 'contexts'",
        "contexts": names,
        "class_counts": {
            "train": dict(zip(names, train_counts.tolist(), strict=True)),
            "val": dict(zip(names, val_counts.tolist(), strict=True)),
        },
        "class_frequencies": {
            "train": dict(zip(names, (train_counts / len(y_train)).tolist(), strict=True)),
            "val": dict(zip(names, (val_counts / len(y_val)).tolist(), strict=True)),
        },
        "class_weights": None
        if weights is None
        else dict(zip(names, weights.tolist(), strict=True)),
        "best_epoch": run.best_round,
        "epochs": epochs,
        "n_train": len(y_train),
        "n_val": len(y_val),
        "n_train_episodes": int(torch.unique(episode[train_rows]).numel()),
        "n_val_episodes": len(val_episodes),
        "num_beams": int(scan.shape[1]),
        "checkpoint": str(out / CHECKPOINT),
    }
    atomic_write_json(out / RESULTS, result, indent=1)
    title = f"held-out accuracy {s['accuracy']:.3f}"
    plot_confusion(conf, out / "confusion.png", CONTEXTS, title=title)
    return result
