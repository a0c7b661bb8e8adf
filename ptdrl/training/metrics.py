"""Classification metrics: the confusion matrix, accuracy, balanced accuracy, per-class recall
and precision, and a text table of the matrix (the context classifier reports them)."""

from __future__ import annotations

import math
from typing import Any

import torch


def confusion_matrix(true: torch.Tensor, pred: torch.Tensor, num_classes: int) -> torch.Tensor:
    """Counts ``[C, C]`` (int64): entry ``[i, j]`` = rows of true class ``i`` predicted ``j``.
    ``true``, ``pred``: integer labels of the same shape, in ``0..C-1``."""
    true, pred = true.reshape(-1).long(), pred.reshape(-1).long()
    if true.shape != pred.shape:
        raise ValueError(f"confusion_matrix: {true.numel()} true labels, {pred.numel()} predicted")
    for name, labels in (("true", true), ("pred", pred)):
        if labels.numel() and (int(labels.min()) < 0 or int(labels.max()) >= num_classes):
            raise ValueError(f"confusion_matrix: {name} labels outside 0..{num_classes - 1}")
    flat = true * num_classes + pred
    return torch.bincount(flat, minlength=num_classes * num_classes).reshape(
        num_classes, num_classes
    )


def classification_summary(conf: torch.Tensor) -> dict[str, Any]:
    """Accuracy, balanced accuracy (mean recall over present classes), per-class recall and
    precision (``None`` where undefined) of a confusion matrix."""
    conf = conf.double()
    total, true_n, pred_n, hits = conf.sum(), conf.sum(1), conf.sum(0), conf.diagonal()
    recall = [float(h / t) if t > 0 else None for h, t in zip(hits, true_n, strict=True)]
    precision = [float(h / p) if p > 0 else None for h, p in zip(hits, pred_n, strict=True)]
    present = [r for r in recall if r is not None]
    return {
        "accuracy": float(hits.sum() / total) if total > 0 else math.nan,
        "balanced_accuracy": sum(present) / len(present) if present else math.nan,
        "recall": recall,
        "precision": precision,
    }


def format_confusion(conf: torch.Tensor, names: tuple[str, ...]) -> str:
    """The confusion matrix as a text table (rows = true, columns = predicted), with recall."""
    width = max(9, *(len(n) + 1 for n in names))
    head = "true \\ pred".ljust(width + 2) + "".join(n.rjust(width) for n in names) + "   recall"
    lines = [head]
    for i, name in enumerate(names):
        row = conf[i]
        total = int(row.sum())
        recall = f"{int(row[i]) / total:8.3f}" if total else "       -"
        cells = "".join(str(int(v)).rjust(width) for v in row)
        lines.append(name.ljust(width + 2) + cells + " " + recall)
    return "\n".join(lines)
