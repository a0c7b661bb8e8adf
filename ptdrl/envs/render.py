"""Pictures of a simulated world: map, humans, robot, global path, scan and cost-map inset.

:func:`render_world` draws a :class:`World` (the whole map, or with ``zoom`` a fixed-size local
view around the robot); :func:`render_env` draws one env of a :class:`NavEnv` after a step (plus
the DWA's chosen rollout and a text box with the parameter set in force); :func:`save_episode`
writes frames to a GIF or MP4.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.patches import Circle

from ptdrl.envs.navstack.costmap import LocalCostmap, to_occupancy_grid
from ptdrl.envs.navstack.global_planner import GlobalPlan
from ptdrl.envs.navstack.global_planner import local_goal as _local_goal
from ptdrl.envs.world.world import World

if TYPE_CHECKING:
    from ptdrl.envs.nav_env import NavEnv

# Fixed frame of the zoomed (local) view, inches at ``dpi``: 880 x 528 px at the default 110 dpi
# (both multiples of 16, as video encoders like).
ZOOM_FIGSIZE = (8.0, 4.8)
_WALL_GRAY = 0.3 / 1.3  # the map's occupied shade (gray colormap, vmin=-0.3, vmax=1)


def render_world(
    world: World,
    plan: GlobalPlan | None = None,
    cmap: LocalCostmap | None = None,
    local_goal: torch.Tensor | None = None,
    env: int = 0,
    title: str | None = None,
    dpi: int = 110,
    *,
    zoom: float | None = None,
    trajectory: torch.Tensor | np.ndarray | None = None,
    text: str | None = None,
) -> np.ndarray:
    """RGB image ``[H, W, 3]`` uint8 of environment ``env``.

    ``zoom`` (m): show only a square of this half-width around the robot, in a fixed-size frame
    (:data:`ZOOM_FIGSIZE`) with the cost-map inset and ``text`` beside the view; else the whole
    map (frame size set by the map's aspect). ``trajectory [T, 2]``: world points drawn as the
    local planner's rollout. ``text``: a multi-line note drawn in a box.
    """
    occ = world.map
    res, (ox, oy) = occ.resolution, occ.origin
    h, w = occ.shape
    robot = world.robot
    rx, ry = robot.pos[env].tolist()
    th = float(robot.heading[env])
    occupied = occ.occupied.cpu().numpy()
    if zoom is None:
        free = ~occupied
        rows, cols = np.nonzero(free)
        x0, x1 = ox + cols.min() * res - 1, ox + (cols.max() + 1) * res + 1
        y0, y1 = oy + rows.min() * res - 1, oy + (rows.max() + 1) * res + 1
        aspect = (y1 - y0) / max(x1 - x0, 1e-6)
        fig = plt.figure(figsize=(7.0, min(7.0 * aspect, 14.0) + 0.6), dpi=dpi)
        ax = fig.add_axes((0.085, 0.04, 0.88, 0.9))
        r0, r1, c0, c1 = 0, h, 0, w
        scan_size = 2.0
    else:
        half = float(zoom)
        if half <= 0:
            raise ValueError(f"zoom must be a positive half-width in m, got {zoom}")
        x0, x1, y0, y1 = rx - half, rx + half, ry - half, ry + half
        fig = plt.figure(figsize=ZOOM_FIGSIZE, dpi=dpi)
        fw, fh = ZOOM_FIGSIZE
        side = 0.81 * fh  # square view, inches
        ax = fig.add_axes((0.6 / fw, 0.105, side / fw, side / fh))
        # Only the map cells in view (drawing the whole map each frame is slow).
        c0 = min(max(math.floor((x0 - ox) / res) - 1, 0), w - 1)
        c1 = max(min(math.ceil((x1 - ox) / res) + 1, w), c0 + 1)
        r0 = min(max(math.floor((y0 - oy) / res) - 1, 0), h - 1)
        r1 = max(min(math.ceil((y1 - oy) / res) + 1, h), r0 + 1)
        ax.set_facecolor(plt.get_cmap("gray")(_WALL_GRAY))  # outside the map: like a wall
        scan_size = 6.0
    ax.imshow(
        (~occupied[r0:r1, c0:c1]).astype(np.float32),
        cmap="gray",
        origin="lower",
        extent=(ox + c0 * res, ox + c1 * res, oy + r0 * res, oy + r1 * res),
        vmin=-0.3,
        vmax=1.0,
        interpolation="nearest",
    )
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
        s=scan_size,
        c="tab:red",
        label="scan",
    )
    margin = 1.0
    for (hx, hy), r, wc in zip(
        world.crowd.pos[env].tolist(),
        world.crowd.radius[env].tolist(),
        world.crowd.is_wheelchair[env].tolist(),
        strict=True,
    ):
        if x0 - margin <= hx <= x1 + margin and y0 - margin <= hy <= y1 + margin:
            ax.add_patch(Circle((hx, hy), r, color="tab:purple" if wc else "tab:blue", alpha=0.8))
    if trajectory is not None:
        traj = torch.as_tensor(trajectory).detach().cpu().numpy().reshape(-1, 2)
        ax.plot(
            traj[:, 0],
            traj[:, 1],
            "-",
            color="deepskyblue",
            lw=2.5,
            solid_capstyle="round",
            zorder=7,
            label="DWA trajectory",
        )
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
        rect = (0.70, 0.72, 0.25, 0.2) if zoom is None else (0.635, 0.50, 0.33, 0.40)
        inset = fig.add_axes(rect)
        inset.imshow(
            to_occupancy_grid(cmap.costs[env]).cpu().numpy(),
            origin="lower",
            cmap="magma",
            vmin=0,
            vmax=100,
        )
        # The robot (and the rollout) in the window's cell frame; imshow's cell centres are
        # integers, so a continuous coordinate c is drawn at c - 0.5.
        b = cmap.costs.shape[0]
        me = cmap.world_to_window(robot.pos[:, None])[env, 0].cpu().numpy() - 0.5
        if trajectory is not None:
            points = torch.as_tensor(traj, dtype=torch.float32, device=cmap.costs.device)
            t_cells = cmap.world_to_window(points[None].expand(b, -1, -1))[env].cpu().numpy()
            inset.plot(t_cells[:, 0] - 0.5, t_cells[:, 1] - 0.5, "-", color="deepskyblue", lw=1.5)
        inset.plot(*me, marker="o", ms=4, color="tab:orange")
        inset.set_xlim(-0.5, s - 0.5)
        inset.set_ylim(-0.5, s - 0.5)
        inset.set_title("local cost-map (0-100)", fontsize=7 if zoom is None else 8)
        inset.set_xticks([])
        inset.set_yticks([])
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{occ.name} — env {env}, {world.crowd.pos.shape[1]} humans", fontsize=9)
    box_style = {"boxstyle": "round,pad=0.4", "facecolor": "white", "alpha": 0.9, "lw": 0.5}
    if zoom is None:
        ax.legend(loc="lower left", fontsize=7)
        if text:
            ax.text(
                0.02,
                0.98,
                text,
                transform=ax.transAxes,
                va="top",
                ha="left",
                fontsize=7,
                family="monospace",
                bbox=box_style,
                zorder=10,
            )
    else:
        handles, labels = ax.get_legend_handles_labels()
        fig.legend(
            handles, labels, loc="lower right", bbox_to_anchor=(0.985, 0.015), fontsize=7, ncol=2
        )
        if text:
            fig.text(
                0.635,
                0.445,
                text,
                va="top",
                ha="left",
                fontsize=8,
                family="monospace",
                bbox=box_style,
            )
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def env_status_text(env: NavEnv, index: int = 0) -> str:
    """The text box of :func:`render_env`: step, context, parameter set, cmd_vel, planner."""
    from ptdrl.envs.contexts import CONTEXTS
    from ptdrl.params import INFLATION_RADIUS, MAX_VEL_THETA, MAX_VEL_X

    k = int(env.param_set[index])
    row = env.param_sets.table[k]
    v, wz = env.cmd[index].tolist()
    context = CONTEXTS[int(env.ground_truth_contexts()[index])]
    dwa = env.last_dwa
    if dwa is None or int(env.step_count[index]) == 0:
        planner = "-- (no step yet)"
    elif bool(dwa.valid[index]):
        planner = "ok"
    else:
        planner = "recovery (no valid rollout)"
    remaining = float(env.world.distance_to_goal()[index])
    state = "collided" if bool(env.world.collided[index]) else f"{remaining:.1f} m to goal"
    return "\n".join(
        [
            f"step {int(env.step_count[index]):4d}   context: {context}",
            f"set {env.param_sets.names[k]!r} (#{k}): v<={float(row[MAX_VEL_X]):.2f} m/s,",
            f"  w<={float(row[MAX_VEL_THETA]):.2f} rad/s, infl {float(row[INFLATION_RADIUS]):.2f} m",
            f"cmd_vel: v={v:+.2f} m/s  w={wz:+.2f} rad/s",
            f"DWA: {planner}",
            state,
        ]
    )


def render_env(
    env: NavEnv,
    index: int = 0,
    zoom: float | None = None,
    title: str | None = None,
    dpi: int = 110,
) -> np.ndarray:
    """RGB frame ``[H, W, 3]`` uint8 of env ``index`` of a :class:`NavEnv`: the world, global
    path, cost-map and local goal, the DWA's chosen rollout of the last step (if any), and a box
    with the step, context, parameter set in force and ``cmd_vel``.

    ``zoom`` (m): half-width of a local view around the robot (fast, fixed frame size); None
    draws the whole map (the frame size depends only on the map, so it too is fixed over an
    episode).
    """
    b = env.batch_size[0]
    if not 0 <= index < b:
        raise IndexError(f"env index {index} out of range for batch size {b}")
    # NavEnv keeps the last step's DWA result across resets: no rollout at an episode's start.
    fresh = env.last_dwa is None or int(env.step_count[index]) == 0
    trajectory = None if fresh else env.last_dwa.trajectory[index]
    return render_world(
        env.world,
        env.plan,
        env.costmap,
        _local_goal(env.plan, env.costmap),
        env=index,
        title=title,
        dpi=dpi,
        zoom=zoom,
        trajectory=trajectory,
        text=env_status_text(env, index),
    )


def check_episode_path(path: str | Path) -> Path:
    """``path`` if :func:`save_episode` can write it (``.gif``; ``.mp4`` with imageio-ffmpeg),
    else a ``ValueError`` / ``RuntimeError`` saying what to do. Call it before a long rollout."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"save_episode: unsupported format {path.suffix!r}; use .gif or .mp4")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise RuntimeError(
            "save_episode: writing .mp4 needs the 'imageio-ffmpeg' package, which is not "
            "installed; save a .gif instead or run `pip install imageio-ffmpeg`"
        )
    return path


def save_episode(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10.0) -> Path:
    """Write equal-sized RGB frames ``[H, W, 3]`` uint8 to ``path``: a looping GIF (``.gif``) or
    an MP4 (``.mp4``, needs the ``imageio-ffmpeg`` package). Returns the path.

    Note: GIF writing (Pillow) merges a frame identical to the previous one into it.
    """
    import imageio.v3 as iio

    path = check_episode_path(path)
    if len(frames) == 0:
        raise ValueError("save_episode: no frames")
    shapes = {np.shape(f) for f in frames}
    if len(shapes) != 1:
        raise ValueError(f"save_episode: frames differ in size {sorted(shapes)}")
    stack = np.stack([np.asarray(f, dtype=np.uint8) for f in frames])
    if stack.ndim != 4 or stack.shape[-1] != 3:
        raise ValueError(f"save_episode: frames must be [H, W, 3], got {stack.shape[1:]}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, stack, extension=".gif", duration=1000.0 / fps, loop=0)
    else:
        iio.imwrite(path, stack, plugin="FFMPEG", fps=fps, codec="libx264", macro_block_size=16)
    return path


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB array to ``path`` (PNG)."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path
