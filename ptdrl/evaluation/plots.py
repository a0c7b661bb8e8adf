"""Figures of the evaluation: the paper's value-function figure and paired trajectories."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
import torch

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.reward import step_reward
from ptdrl.envs.world.maps import OccupancyMap

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def visit_reward_grid(
    trace: dict[str, torch.Tensor],
    context: int,
    w: float,
    d: float,
    v_max: float,
    speed_edges: np.ndarray,
    dist_edges: np.ndarray,
    attribution: str = "gt",
) -> tuple[np.ndarray, np.ndarray]:
    """Visits and accumulated reward ``[len(dist_edges)-1, len(speed_edges)-1]`` of the running
    steps in ``context``: per step ``r = |v| (-w if min_dist < d else 1) - v_max``
    (:func:`~ptdrl.envs.reward.step_reward`, in float64)."""
    active = trace["trace_active"].bool()
    ctx = trace[f"trace_context_{attribution}"]
    mask = (active & (ctx == context)).reshape(-1)
    speed = trace["trace_speed"].reshape(-1)[mask]
    dist = trace["trace_min_dist"].reshape(-1)[mask]
    reward = step_reward(speed.double(), dist, w, d, v_max).numpy()
    speed, dist = speed.numpy(), dist.numpy()
    visits, _, _ = np.histogram2d(dist, speed, bins=[dist_edges, speed_edges])
    acc, _, _ = np.histogram2d(dist, speed, bins=[dist_edges, speed_edges], weights=reward)
    return visits, acc


def plot_value_function(
    traces: dict[str, dict[str, torch.Tensor]],
    methods: Sequence[str],
    w: float,
    d: float,
    v_max: float,
    path: str | Path,
    attribution: str = "gt",
    max_speed: float = 1.6,
    max_dist: float = 3.5,
) -> None:
    """Rows = methods, columns = contexts: colour = reward accumulated at each (speed, minimum
    lidar distance) cell, contours = how often the robot was there (log visits)."""
    speed_edges = np.linspace(0.0, max_speed, 17)
    dist_edges = np.linspace(0.0, max_dist, 15)
    grids = {
        (m, c): visit_reward_grid(traces[m], c, w, d, v_max, speed_edges, dist_edges, attribution)
        for m in methods
        for c in range(len(CONTEXTS))
    }
    vmax = max(1e-9, max(np.abs(acc).max() for _, acc in grids.values()))
    fig, axes = plt.subplots(
        len(methods),
        len(CONTEXTS),
        figsize=(3.2 * len(CONTEXTS), 2.6 * len(methods)),
        squeeze=False,
    )
    extent = (speed_edges[0], speed_edges[-1], dist_edges[0], dist_edges[-1])
    image = None
    for i, m in enumerate(methods):
        for c, ctx in enumerate(CONTEXTS):
            ax = axes[i, c]
            visits, acc = grids[m, c]
            image = ax.imshow(
                acc,
                origin="lower",
                extent=extent,
                aspect="auto",
                cmap="RdBu",
                vmin=-vmax,
                vmax=vmax,
            )
            if visits.max() > 0:
                xs = 0.5 * (speed_edges[1:] + speed_edges[:-1])
                ys = 0.5 * (dist_edges[1:] + dist_edges[:-1])
                ax.contour(xs, ys, np.log1p(visits), levels=4, colors="k", linewidths=0.6)
            ax.axhline(d, color="tab:orange", lw=0.8, ls="--")
            ax.set_title(f"{m} · {ctx} ({int(visits.sum())} steps)", fontsize=8)
            if i == len(methods) - 1:
                ax.set_xlabel("speed |v| (m/s)", fontsize=8)
            if c == 0:
                ax.set_ylabel("min lidar distance (m)", fontsize=8)
            ax.tick_params(labelsize=7)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.6, label=f"accumulated reward (w={w:g})")
    fig.suptitle(
        f"where each method drove and what it earned there (contexts: {attribution}; dashed: d)",
        fontsize=10,
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _map_image(occ_map: OccupancyMap) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The occupancy grid as a float image ``[H, W]`` and its extent (m) for ``imshow``."""
    grid = occ_map.occupied.cpu().numpy().astype(float)
    res, (ox, oy) = occ_map.resolution, occ_map.origin
    h, w = grid.shape
    return grid, (ox, ox + w * res, oy, oy + h * res)


def plot_trajectories(
    occ_map: OccupancyMap,
    traces: dict[str, dict[str, torch.Tensor]],
    methods: Sequence[str],
    episodes: Sequence[int],
    set_names: Sequence[str],
    path: str | Path,
) -> None:
    """One panel per (episode, method): the robot's path on the map, coloured by the set in force."""
    grid, extent = _map_image(occ_map)
    cmap = plt.get_cmap("tab10")
    fig, axes = plt.subplots(
        len(episodes),
        len(methods),
        figsize=(3.6 * len(methods), 3.0 * len(episodes)),
        squeeze=False,
    )
    for r, ep in enumerate(episodes):
        for c, m in enumerate(methods):
            ax = axes[r, c]
            ax.imshow(grid, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.5)
            tr = traces[m]
            alive = tr["trace_active"][:, ep].bool().numpy()
            pos = tr["trace_pos"][:, ep].numpy()[alive]
            act = tr["trace_action"][:, ep].numpy()[alive]
            if len(pos):
                # (-1: continuous parameters that are no set, APPLR's: grey)
                colours = [cmap(a % 10) if a >= 0 else "0.55" for a in act]
                ax.scatter(pos[:, 0], pos[:, 1], c=colours, s=2)
                ax.plot(*pos[0], "go", ms=5)
                ax.plot(*pos[-1], "rx", ms=6)
                pad = 2.0
                ax.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad)
                ax.set_ylim(pos[:, 1].min() - pad, pos[:, 1].max() + pad)
            ax.set_title(f"episode {ep} · {m} ({alive.sum() / 10:.0f} s)", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    handles = [
        plt.Line2D([], [], marker="o", ls="", color=cmap(i % 10), label=n)
        for i, n in enumerate(set_names)
    ]
    if any(bool((traces[m]["trace_action"] < 0).any()) for m in methods):
        handles.append(plt.Line2D([], [], marker="o", ls="", color="0.55", label="no set"))
    fig.legend(handles=handles, title="set", loc="center right", fontsize=7)
    fig.tight_layout(rect=(0, 0, 0.93, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_failures(
    occ_map: OccupancyMap,
    pos: torch.Tensor,
    records: Sequence[dict],
    failures: Sequence[dict],
    title: str,
    path: str | Path,
) -> None:
    """The map with every episode's path (``pos [T + 1, B, 2]``, m; successes faint green) and,
    for each failed one (:func:`~ptdrl.evaluation.failures.classify_failures` rows), its path
    and end point in the colour of its failure class, labelled with the episode."""
    grid, extent = _map_image(occ_map)
    aspect = grid.shape[1] / grid.shape[0]
    fig, ax = plt.subplots(figsize=(min(14.0, 3.0 + 8.0 * aspect), 8.0))
    ax.imshow(grid, origin="lower", extent=extent, cmap="Greys")
    classes = sorted({f["failure"] for f in failures})
    colour = {c: plt.get_cmap("tab10")(i % 10) for i, c in enumerate(classes)}
    failed = {f["episode"]: f for f in failures}
    for rec in records:
        i, n = rec["episode"], rec["steps"]
        p = pos[: n + 1, i].numpy()
        f = failed.get(i)
        if f is None:
            ax.plot(p[:, 0], p[:, 1], color="tab:green", lw=0.6, alpha=0.3)
            continue
        c = colour[f["failure"]]
        ax.plot(p[:, 0], p[:, 1], color=c, lw=0.9, alpha=0.8)
        ax.plot(*p[-1], "x", color=c, ms=8, mew=2)
        ax.annotate(str(i), p[-1], textcoords="offset points", xytext=(3, 3), fontsize=7)
    handles = [plt.Line2D([], [], color="tab:green", alpha=0.5, label="success")]
    handles += [plt.Line2D([], [], marker="x", color=colour[c], label=c) for c in classes]
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
