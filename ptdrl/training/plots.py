"""Learning-curve figure of a DDQN run."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np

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
    episodes: list[dict], history: list[dict], path: str | Path, window: int = 50
) -> None:
    """Four panels against frames: episode return (dots and a ``window``-episode mean), success
    and collision rates (``window``-episode means), the TD loss and ε."""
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
    ax.plot(frames, [h["epsilon"] for h in history], color="tab:gray", label="ε")
    ax.plot(frames, [h["beta"] for h in history], color="tab:orange", label="PER β")
    ax.set_xlabel("frames")
    ax.legend(fontsize=8)
    fps = [h["fps"] for h in history]
    med = float(np.median(fps)) if fps else math.nan
    fig.suptitle(f"DDQN: {len(episodes)} episodes, median {med:.0f} frames/s", fontsize=11)
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
