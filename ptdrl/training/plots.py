"""Figures of the training stages: the DDQN learning curve, the VAE's loss curves and
reconstructions, the MDN-RNN's loss curve, the context classifier's confusion matrix."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
import torch

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def _rolling(x: np.ndarray, window: int) -> np.ndarray:
    if x.size == 0:
        return x
    window = max(1, min(window, x.size))
    c = np.cumsum(np.insert(x, 0, 0.0))
    idx = np.arange(x.size)
    lo = np.maximum(0, idx + 1 - window)
    out = (c[idx + 1] - c[lo]) / (idx + 1 - lo)
    return out


def plot_learning_curve(
    episodes: list[dict],
    history: list[dict],
    path: str | Path,
    window: int = 50,
    title: str = "DDQN",
) -> None:
    """Four panels against frames: episode return (dots and a ``window``-episode mean), success
    and collision rates (``window``-episode means), the TD loss and the exploration schedule
    (ε and PER's β of the DDQN, σ of the TD3); ``title``: the learner's name."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ep_frames = np.array([e["frames"] for e in episodes], dtype=float)
    ret = np.array([e["reward"] for e in episodes], dtype=float)
    ax = axes[0, 0]
    if ret.size:
        ax.plot(ep_frames, ret, ".", ms=2, alpha=0.3, color="tab:blue", label="episode")
        ax.plot(ep_frames, _rolling(ret, window), color="tab:blue", label=f"mean of {window}")
    ax.set_ylabel("episode return (incl. terminal terms)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for key, color in (("success", "tab:green"), ("collision", "tab:red")):
        vals = np.array([e[key] for e in episodes], dtype=float)
        if vals.size and not np.isnan(vals).all():
            ax.plot(ep_frames, _rolling(vals, window), color=color, label=key)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel(f"rate (mean of {window} episodes)")
    ax.legend(fontsize=8)
    frames = np.array([h["frames"] for h in history], dtype=float)
    loss = np.array([h["loss"] for h in history], dtype=float)
    ax = axes[1, 0]
    ok = ~np.isnan(loss)
    if ok.any():
        ax.plot(frames[ok], loss[ok], color="tab:purple", lw=0.8)
        if (loss[ok] > 0).all():
            ax.set_yscale("log")
    ax.set_ylabel("TD loss (per batch mean)")
    ax.set_xlabel("frames")
    ax = axes[1, 1]
    schedules = (("epsilon", "ε", "tab:gray"), ("beta", "PER β", "tab:orange"))
    schedules += (("sigma", "exploration σ", "tab:gray"),)
    for key, label, color in schedules:  # those the learner logs (DDQN: ε, β; TD3: σ)
        if history and key in history[0]:
            ax.plot(frames, [h[key] for h in history], color=color, label=label)
    ax.set_xlabel("frames")
    ax.legend(fontsize=8)
    fps = [h["fps"] for h in history]
    med = float(np.median(fps)) if fps else math.nan
    fig.suptitle(f"{title}: {len(episodes)} episodes, median {med:.0f} frames/s", fontsize=11)
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_greedy_curve(
    greedy: list[dict], lines: dict[str, dict[str, float]], w: float, path: str | Path
) -> None:
    """The greedy tuner's mean total reward (w) and success rate on fixed held-out routes
    against frames, each baseline on the same routes as a horizontal line."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    frames = [g["frames"] for g in greedy]
    for ax, key, label in (
        (axes[0], "reward", f"total reward (w={w:g}), mean over routes"),
        (axes[1], "success", "success rate"),
    ):
        ax.plot(frames, [g[key] for g in greedy], "o-", color="tab:blue", label="greedy tuner")
        for i, (name, scores) in enumerate(lines.items()):
            ax.axhline(scores[key], color=f"C{i + 1}", ls="--", lw=1, label=name)
        ax.set_xlabel("frames")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8)
    fig.suptitle("learning curve on fixed held-out routes", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_vae_losses(history: list[dict], kl_floor: float, baseline: dict, path: Path) -> None:
    """Train / val objective, reconstruction, KL (with the free-bits floor) and the val
    per-pixel errors (with the mean-map baseline) per epoch."""
    epochs = [r["epoch"] for r in history]

    def series(key: str) -> tuple[list, list]:
        pts = [(r["epoch"], r[key]) for r in history if key in r]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    panels = (("loss", "objective (recon + KL)"), ("recon", "reconstruction (sum over pixels)"))
    for ax, (key, title) in zip(axes[0], panels, strict=True):
        for split in ("train", "val"):
            ax.plot(*series(f"{split}_{key}"), marker=".", label=split)
        ax.set_title(title, fontsize=10)
    ax = axes[1, 0]
    for split in ("train", "val"):
        ax.plot(*series(f"{split}_kl_raw"), marker=".", label=f"{split} KL")
    ax.axhline(kl_floor, color="gray", ls="--", label="free bits")
    ax.set_title("KL to N(0, I) per map (nats)", fontsize=10)
    ax = axes[1, 1]
    for key in ("mse", "mae"):
        (line,) = ax.plot(*series(f"val_{key}_pixel"), marker=".", label=f"val {key.upper()}")
        ax.axhline(
            baseline[f"{key}_pixel"], color=line.get_color(), ls=":", label=f"mean map {key}"
        )
    ax.set_yscale("log")
    ax.set_title("held-out per-pixel error (0-1 scale, z = mu)", fontsize=10)
    for ax in axes.flat:
        ax.set_xlabel("epoch")
        ax.set_xlim(min(epochs) - 0.2, max(epochs) + 0.2)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_reconstructions(x: torch.Tensor, recon: torch.Tensor, path: Path) -> None:
    """Cost-maps ``x`` ``[n, 1, H, W]`` (0-1, top row) above their reconstructions ``recon``
    (bottom row, with the per-map MSE); black = lethal (1.0), white = free."""
    n = x.shape[0]
    mse = (recon - x).square().mean((1, 2, 3))
    fig, axes = plt.subplots(2, n, figsize=(1.6 * n, 3.6), squeeze=False)
    for j in range(n):
        for i, (img, label) in enumerate(((x, "held-out"), (recon, "VAE"))):
            ax = axes[i, j]
            ax.imshow(img[j, 0].cpu().numpy(), cmap="gray_r", vmin=0.0, vmax=1.0, origin="lower")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(label)
        axes[1, j].set_xlabel(f"MSE {float(mse[j]):.4f}", fontsize=8)
    fig.suptitle("held-out cost-maps (top) and reconstructions (bottom)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_mdnrnn_losses(rows: list[dict], path: Path) -> None:
    """Running train NLL and validation NLL per gradient step, beside the persistence
    baseline's validation NLL (nats per latent dim)."""
    steps = [r["step"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, [r["train_nll"] for r in rows], label="train (running mean)")
    ax.plot(steps, [r["val_nll"] for r in rows], label="validation")
    ax.axhline(rows[0]["val_persistence_nll"], color="k", ls="--", label="persistence (val)")
    ax.set_xlabel("gradient step")
    ax.set_ylabel("NLL [nats / latent dim]")
    ax.set_title("MDN-RNN")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_confusion(
    conf: torch.Tensor, path: str | Path, names: tuple[str, ...], title: str = ""
) -> None:
    """Confusion matrix ``[C, C]`` (rows = true, columns = predicted, in the order of
    ``names``): colours are row-normalised (recall), each cell shows its count and its share
    of the row."""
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
