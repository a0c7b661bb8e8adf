"""APPLD's context classifier: collect labelled lidar scans from NavEnv, train, report.

    python experiments/train_appld.py [total_frames=8000] [crowd.num_humans=20] [train.epochs=30]

:func:`collect_context_data` drives NavEnv with random parameter switching (a TorchRL
``Collector``) and keeps, per control step, the scan and the simulator's ground-truth context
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

import csv
import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib
import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from tqdm import tqdm

from ptdrl.collectors.random_switch import RandomSwitchPolicy
from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.factory import make_nav_env
from ptdrl.modules.context_classifier import (
    ContextClassifier,
    load_context_classifier,
    save_context_classifier,
)
from ptdrl.training.vae import split_by_episode

matplotlib.use("Agg")
import matplotlib.pyplot as plt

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
TRAIN_REQUIRED = ("epochs", "batch_size", "lr", "val_fraction", "seed")
_EVAL_BATCH = 4096


# ----------------------------------------------------------------------------- data


def collect_context_data(
    nav_cfg: Mapping[str, Any],
    total_frames: int,
    batch_size: int,
    seed: int,
    min_hold: int,
    max_hold: int,
    progress: bool = True,
    frames_per_batch: int | None = None,
) -> TensorDict:
    """``total_frames`` labelled scans from ``batch_size`` NavEnvs (``nav_cfg``: a resolved
    ``conf/nav.yaml``) under :class:`RandomSwitchPolicy` (sets held ``U{min_hold..max_hold}``
    steps), collected by a TorchRL ``Collector`` (envs auto-reset).

    Returns a TensorDict ``[N]``: ``scan [N, beams]`` float32 (m), ``context [N]`` int64
    (``CONTEXTS`` index), ``episode [N]`` int64 (unique per episode, the collector's
    trajectory id) and ``step [N]`` int64 (index in the episode); all at the same control step.
    Rows are in collector order (per batch: env-major, then time)."""
    if total_frames < 1 or batch_size < 1:
        raise ValueError(
            f"collect_context_data: need total_frames >= 1 and batch_size >= 1, got "
            f"{total_frames}, {batch_size}"
        )
    env = make_nav_env(nav_cfg, batch_size=batch_size, seed=seed)
    policy = RandomSwitchPolicy(len(env.param_sets), batch_size, min_hold, max_hold, seed)
    steps = math.ceil(total_frames / batch_size)  # per env
    if frames_per_batch is None:
        frames_per_batch = batch_size * min(steps, 200)
    fpb = max(batch_size, (frames_per_batch // batch_size) * batch_size)
    collector = Collector(
        env,
        policy,
        frames_per_batch=fpb,
        total_frames=-1,
        split_trajs=False,
        auto_register_policy_transforms=False,
    )
    parts: list[TensorDict] = []
    rows = 0
    bar = tqdm(total=total_frames, desc="collecting", unit="step", disable=not progress)
    try:
        for batch in collector:
            flat = batch.reshape(-1)
            part = TensorDict(
                {
                    "scan": flat.get("scan").float(),
                    "context": flat.get("context").reshape(-1).long(),
                    "episode": flat.get(("collector", "traj_ids")).reshape(-1).long(),
                    "step": flat.get("episode_step").reshape(-1).long(),
                },
                batch_size=flat.batch_size,
            ).cpu()
            n = min(part.shape[0], total_frames - rows)
            parts.append(part[:n])
            rows += n
            bar.update(n)
            if rows >= total_frames:
                break
    finally:
        bar.close()
        collector.shutdown()
    return torch.cat(parts)


def _check_data(data: TensorDictBase, num_contexts: int) -> tuple[torch.Tensor, ...]:
    """``(scan [N, beams] float, context [N] long, episode [N] long)`` of ``data``; errors name
    the field."""
    for key in ("scan", "context", "episode"):
        if key not in data.keys():
            raise ValueError(
                f"context data: no field '{key}' (has {sorted(data.keys())}); see collect_context_data"
            )
    scan, context, episode = data.get("scan"), data.get("context"), data.get("episode")
    n = scan.shape[0] if scan.dim() else 0
    if scan.dim() != 2 or n == 0:
        raise ValueError(f"context data: field 'scan' must be [N, beams], got {list(scan.shape)}")
    if context.numel() != n or context.dtype.is_floating_point:
        raise ValueError(
            f"context data: field 'context' must be integer [N] (N = {n}), got "
            f"{context.dtype} {list(context.shape)}"
        )
    if episode.numel() != n or episode.dtype.is_floating_point:
        raise ValueError(
            f"context data: field 'episode' must be integer [N] (N = {n}), got "
            f"{episode.dtype} {list(episode.shape)}"
        )
    context = context.reshape(-1).long()
    lo, hi = int(context.min()), int(context.max())
    if lo < 0 or hi >= num_contexts:
        raise ValueError(
            f"context data: field 'context' must lie in 0..{num_contexts - 1}, got {lo}..{hi}"
        )
    return scan.float(), context, episode.reshape(-1).long()


# ----------------------------------------------------------------------------- metrics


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


def _summary(conf: torch.Tensor) -> dict[str, Any]:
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


def format_confusion(conf: torch.Tensor, names: tuple[str, ...] = CONTEXTS) -> str:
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
    missing = [k for k in TRAIN_REQUIRED if k not in tc]
    if missing:
        raise KeyError(f"context classifier config: missing keys train.{missing}")
    epochs, batch_size, lr = int(tc["epochs"]), int(tc["batch_size"]), float(tc["lr"])
    if epochs < 1 or batch_size < 1 or not lr > 0:
        raise ValueError(
            f"context classifier config: need train.epochs >= 1, train.batch_size >= 1 and "
            f"train.lr > 0, got {epochs}, {batch_size}, {lr}"
        )
    seed, progress = int(tc["seed"]), bool(cfg.get("progress", True))
    num_contexts = len(CONTEXTS)
    scan, context, episode = _check_data(data, num_contexts)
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

    csv_file = (out / "metrics.csv").open("w", newline="")
    writer = csv.DictWriter(csv_file, fieldnames=list(METRICS))
    writer.writeheader()

    def record(row: dict) -> None:
        writer.writerow({k: row.get(k, "") for k in METRICS})
        csv_file.flush()

    def val_metrics() -> dict[str, float]:
        loss, pred = _evaluate(model, x_val, y_val, weights)
        s = _summary(confusion_matrix(y_val, pred, num_contexts))
        return {
            "val_loss": loss,
            "val_accuracy": s["accuracy"],
            "val_balanced_accuracy": s["balanced_accuracy"],
        }

    start = time.perf_counter()
    record({"epoch": 0, "seconds": 0.0} | val_metrics())
    best_acc, best_epoch = -1.0, 0
    bar = tqdm(range(1, epochs + 1), desc="epochs", disable=not progress)
    try:
        for epoch in bar:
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
            train_loss = loss_sum / len(x_train)
            if not math.isfinite(train_loss):
                raise FloatingPointError(f"context classifier: non-finite loss in epoch {epoch}")
            m = val_metrics()
            record(
                {
                    "epoch": epoch,
                    "train_loss": train_loss,
                    "train_accuracy": hits / len(x_train),
                    "seconds": time.perf_counter() - start,
                }
                | m
            )
            if m["val_accuracy"] > best_acc:
                best_acc, best_epoch = m["val_accuracy"], epoch
                save_context_classifier(
                    model,
                    out / CHECKPOINT,
                    extra={
                        "train_config": dict(cfg),
                        "epoch": epoch,
                        "val_accuracy": best_acc,
                        "contexts": list(CONTEXTS),
                        "val_episodes": val_episodes,
                    },
                )
            bar.set_postfix(
                loss=f"{train_loss:.3f}", val_acc=f"{m['val_accuracy']:.3f}", best=best_epoch
            )
    finally:
        bar.close()
        csv_file.close()

    best = load_context_classifier(out / CHECKPOINT)
    _, pred = _evaluate(best, x_val, y_val, weights)
    conf = confusion_matrix(y_val, pred, num_contexts)
    s = _summary(conf)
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
        "best_epoch": best_epoch,
        "epochs": epochs,
        "n_train": len(y_train),
        "n_val": len(y_val),
        "n_train_episodes": int(torch.unique(episode[train_rows]).numel()),
        "n_val_episodes": len(val_episodes),
        "num_beams": int(scan.shape[1]),
        "checkpoint": str(out / CHECKPOINT),
    }
    (out / RESULTS).write_text(json.dumps(result, indent=1))
    plot_confusion(conf, out / "confusion.png", title=f"held-out accuracy {s['accuracy']:.3f}")
    return result


# ----------------------------------------------------------------------------- figure


def plot_confusion(
    conf: torch.Tensor, path: str | Path, names: tuple[str, ...] = CONTEXTS, title: str = ""
) -> None:
    """Confusion matrix ``[C, C]`` (rows = true, columns = predicted): colours are row-normalised
    (recall), each cell shows its count and its share of the row."""
    counts = conf.double()
    rows = counts.sum(1, keepdim=True)
    share = torch.where(rows > 0, counts / rows.clamp_min(1), 0.0).numpy()
    c = len(names)
    fig, ax = plt.subplots(figsize=(1.3 * c + 1.8, 1.1 * c + 1.4))
    im = ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0)
    for i in range(c):
        for j in range(c):
            colour = "white" if share[i, j] > 0.5 else "black"
            text = f"{int(conf[i, j])}\n{100 * share[i, j]:.0f}%"
            ax.text(j, i, text, ha="center", va="center", color=colour, fontsize=9)
    ax.set_xticks(range(c), names, rotation=30, ha="right")
    ax.set_yticks(range(c), names)
    ax.set_xlabel("predicted context")
    ax.set_ylabel("true context")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="share of the true context")
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
