"""Pictures of a simulated world: map, humans, robot, global path, scan and cost-map inset."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.patches import Circle

from ptdrl.envs.navstack.costmap import LocalCostmap, to_occupancy_grid
from ptdrl.envs.navstack.global_planner import GlobalPlan
from ptdrl.envs.world.world import World


def render_world(
    world: World,
    plan: GlobalPlan | None = None,
    cmap: LocalCostmap | None = None,
    local_goal: torch.Tensor | None = None,
    env: int = 0,
    title: str | None = None,
    dpi: int = 110,
) -> np.ndarray:
    """RGB image ``[H, W, 3]`` uint8 of environment ``env``."""
    occ = world.map
    free = ~occ.occupied.cpu().numpy()
    rows, cols = np.nonzero(free)
    res, (ox, oy) = occ.resolution, occ.origin
    x0, x1 = ox + cols.min() * res - 1, ox + (cols.max() + 1) * res + 1
    y0, y1 = oy + rows.min() * res - 1, oy + (rows.max() + 1) * res + 1
    aspect = (y1 - y0) / max(x1 - x0, 1e-6)
    fig = plt.figure(figsize=(7.0, min(7.0 * aspect, 14.0) + 0.6), dpi=dpi)
    ax = fig.add_axes((0.06, 0.04, 0.9, 0.9))
    h, w = occ.shape
    ax.imshow(
        free.astype(np.float32),
        cmap="gray",
        origin="lower",
        extent=(ox, ox + w * res, oy, oy + h * res),
        vmin=-0.3,
        vmax=1.0,
        interpolation="nearest",
    )
    robot = world.robot
    rx, ry = robot.pos[env].tolist()
    th = float(robot.heading[env])
    if plan is not None:
        n = int(plan.lengths[env])
        pts = plan.points[env, :n].cpu().numpy()
        ax.plot(pts[:, 0], pts[:, 1], "-", color="tab:green", lw=1.5, label="global path")
        ax.plot(*pts[-1], marker="*", ms=14, color="tab:green")
    # Scan hits.
    ang = th + world.beam_angles.cpu().numpy()
    rng = world.ranges[env].cpu().numpy()
    hit = rng < world.lidar_cfg.max_range
    ax.scatter(
        rx + rng[hit] * np.cos(ang[hit]),
        ry + rng[hit] * np.sin(ang[hit]),
        s=2,
        c="tab:red",
        label="scan",
    )
    for (hx, hy), r, wc in zip(
        world.crowd.pos[env].tolist(),
        world.crowd.radius[env].tolist(),
        world.crowd.is_wheelchair[env].tolist(),
        strict=True,
    ):
        ax.add_patch(Circle((hx, hy), r, color="tab:purple" if wc else "tab:blue", alpha=0.8))
    ax.add_patch(Circle((rx, ry), world.robot_cfg.radius, color="tab:orange", zorder=5))
    ax.arrow(rx, ry, 0.5 * np.cos(th), 0.5 * np.sin(th), width=0.05, color="k", zorder=6)
    if local_goal is not None:
        ax.plot(
            *local_goal[env].tolist(), marker="x", ms=9, mew=2, color="tab:red", label="local goal"
        )
    if cmap is not None:
        corners = cmap.cell_centers_world()[env]
        s = cmap.costs.shape[-1]
        box = corners[[0, 0, s - 1, s - 1, 0], [0, s - 1, s - 1, 0, 0]].cpu().numpy()
        ax.plot(box[:, 0], box[:, 1], "--", color="tab:orange", lw=1)
        inset = fig.add_axes((0.70, 0.72, 0.25, 0.2))
        inset.imshow(
            to_occupancy_grid(cmap.costs[env]).cpu().numpy(),
            origin="lower",
            cmap="magma",
            vmin=0,
            vmax=100,
        )
        inset.set_title("local cost-map (0-100)", fontsize=7)
        inset.set_xticks([])
        inset.set_yticks([])
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(title or f"{occ.name} — env {env}, {world.crowd.pos.shape[1]} humans", fontsize=9)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB array to ``path`` (PNG)."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path
