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
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from PIL import Image

from ptdrl.envs.navstack.costmap import LocalCostmap, to_occupancy_grid
from ptdrl.envs.navstack.global_planner import GlobalPlan
from ptdrl.envs.navstack.global_planner import local_goal as _local_goal
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.world import World

if TYPE_CHECKING:
    from ptdrl.envs.nav_env import NavEnv

# Fixed frame of the zoomed (local) view, inches at ``dpi``: 880 x 528 px at the default 110 dpi
# (both multiples of 16, as video encoders like).
ZOOM_FIGSIZE = (8.0, 4.8)
_WALL_GRAY = 0.3 / 1.3  # the map's occupied shade (gray colormap, vmin=-0.3, vmax=1)


class WorldView:
    """A figure that draws frames of one env's world, kept from frame to frame.

    Building a matplotlib figure (its axes, ticks and artists) takes most of a frame's time, so a
    view builds them once and then only moves what moves: the map's crop, the path, the scan,
    the people, the robot, the DWA rollout, the cost-map inset and the texts. ``zoom`` (m): a
    square of this half-width around the robot in a fixed-size frame (:data:`ZOOM_FIGSIZE`),
    with the cost-map inset and the text beside the view; ``None``: the whole map (frame size
    set by the map's aspect). A view follows its world to another map (it rebuilds itself).
    :meth:`close` frees the figure.
    """

    def __init__(self, zoom: float | None = None, dpi: int = 110) -> None:
        if zoom is not None and not float(zoom) > 0:  # (NaN too)
            raise ValueError(f"zoom must be a positive half-width in m, got {zoom}")
        self.zoom = None if zoom is None else float(zoom)
        self.dpi = int(dpi)
        self._occ: OccupancyMap | None = None  # the map the figure is built for

    def close(self) -> None:
        """Frees the figure and its artists (a later :meth:`draw` builds new ones)."""
        for name in [k for k in vars(self) if k.startswith("_")]:
            delattr(self, name)
        self._occ = None

    def draw(
        self,
        world: World,
        plan: GlobalPlan | None = None,
        cmap: LocalCostmap | None = None,
        local_goal: torch.Tensor | None = None,
        env: int = 0,
        title: str | None = None,
        *,
        trajectory: torch.Tensor | np.ndarray | None = None,
        text: str | None = None,
    ) -> np.ndarray:
        """RGB image ``[H, W, 3]`` uint8 of env ``env`` of ``world``, with ``plan``'s global
        path, the cost-map ``cmap`` (its window outline and an inset), ``local_goal [B, 2]``,
        ``trajectory [T, 2]`` (world points, drawn as the local planner's rollout) and ``text``
        (a multi-line note in a box); each one that is ``None`` is left out."""
        if self._occ is not world.map:
            self._build(world.map)
        occ = self._occ
        res, (ox, oy) = occ.resolution, occ.origin
        robot = world.robot
        rx, ry = robot.pos[env].tolist()
        th = float(robot.heading[env])
        if self.zoom is None:
            x0, x1, y0, y1 = self._bounds
        else:
            half = self.zoom
            x0, x1, y0, y1 = rx - half, rx + half, ry - half, ry + half
            # Only the map cells in view (drawing the whole map each frame is slow).
            h, w = occ.shape
            c0 = min(max(math.floor((x0 - ox) / res) - 1, 0), w - 1)
            c1 = max(min(math.ceil((x1 - ox) / res) + 1, w), c0 + 1)
            r0 = min(max(math.floor((y0 - oy) / res) - 1, 0), h - 1)
            r1 = max(min(math.ceil((y1 - oy) / res) + 1, h), r0 + 1)
            self._map.set_data(self._free[r0:r1, c0:c1])
            self._map.set_extent((ox + c0 * res, ox + c1 * res, oy + r0 * res, oy + r1 * res))
        ax = self._ax
        if plan is not None:
            n = int(plan.lengths[env])
            pts = plan.points[env, :n].cpu().numpy()
            self._path.set_data(pts[:, 0], pts[:, 1])
            self._goal.set_data(pts[-1:, 0], pts[-1:, 1])
        self._path.set_visible(plan is not None)
        self._goal.set_visible(plan is not None)
        ang = th + world.beam_angles.cpu().numpy()
        rng = world.ranges[env].cpu().numpy()
        hit = rng < world.lidar_cfg.max_range
        self._scan.set_offsets(
            np.stack([rx + rng[hit] * np.cos(ang[hit]), ry + rng[hit] * np.sin(ang[hit])], -1)
        )
        for patch in self._people:
            patch.remove()
        self._people = []
        margin = 1.0
        for (hx, hy), r, wc in zip(
            world.crowd.pos[env].tolist(),
            world.crowd.radius[env].tolist(),
            world.crowd.is_wheelchair[env].tolist(),
            strict=True,
        ):
            if x0 - margin <= hx <= x1 + margin and y0 - margin <= hy <= y1 + margin:
                color = "tab:purple" if wc else "tab:blue"
                self._people.append(ax.add_patch(Circle((hx, hy), r, color=color, alpha=0.8)))
        traj = None
        if trajectory is not None:
            traj = torch.as_tensor(trajectory).detach().cpu().numpy().reshape(-1, 2)
            self._rollout.set_data(traj[:, 0], traj[:, 1])
        self._rollout.set_visible(traj is not None)
        self._robot.set_center((rx, ry))
        self._robot.set_radius(world.robot_cfg.radius)
        self._heading.set_data(x=rx, y=ry, dx=0.5 * np.cos(th), dy=0.5 * np.sin(th))
        if local_goal is not None:
            gx, gy = local_goal[env].tolist()
            self._local_goal.set_data([gx], [gy])
        self._local_goal.set_visible(local_goal is not None)
        self._draw_costmap(world, cmap, env, traj)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_title(
            title or f"{occ.name} — env {env}, {world.crowd.pos.shape[1]} humans", fontsize=9
        )
        self._set_legend()
        self._text.set_text(text or "")
        self._text.set_visible(bool(text))
        self._canvas.draw()
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def _build(self, occ: OccupancyMap) -> None:
        """The figure, its axes and every artist, for map ``occ`` (the moving ones empty)."""
        res, (ox, oy) = occ.resolution, occ.origin
        h, w = occ.shape
        occupied = occ.occupied.cpu().numpy()
        self._free = (~occupied).astype(np.float32)
        map_style = {"cmap": "gray", "origin": "lower", "vmin": -0.3, "vmax": 1.0}
        if self.zoom is None:
            rows, cols = np.nonzero(~occupied)
            x0, x1 = ox + cols.min() * res - 1, ox + (cols.max() + 1) * res + 1
            y0, y1 = oy + rows.min() * res - 1, oy + (rows.max() + 1) * res + 1
            self._bounds = (x0, x1, y0, y1)
            aspect = (y1 - y0) / max(x1 - x0, 1e-6)
            fig = Figure(figsize=(7.0, min(7.0 * aspect, 14.0) + 0.6), dpi=self.dpi)
            ax = fig.add_axes((0.085, 0.04, 0.88, 0.9))
            extent = (ox, ox + w * res, oy, oy + h * res)
            self._map = ax.imshow(self._free, extent=extent, interpolation="nearest", **map_style)
            scan_size = 2.0
        else:
            fig = Figure(figsize=ZOOM_FIGSIZE, dpi=self.dpi)
            fw, fh = ZOOM_FIGSIZE
            side = 0.81 * fh  # square view, inches
            ax = fig.add_axes((0.6 / fw, 0.105, side / fw, side / fh))
            ax.set_facecolor(plt.get_cmap("gray")(_WALL_GRAY))  # outside the map: like a wall
            self._map = ax.imshow(self._free[:1, :1], interpolation="nearest", **map_style)
            scan_size = 6.0
        self._canvas = FigureCanvasAgg(fig)
        self._fig, self._ax, self._occ = fig, ax, occ
        # In the order of the legend (and of the artists' drawing among equal z-orders).
        (self._path,) = ax.plot([], [], "-", color="tab:green", lw=1.5, label="global path")
        (self._goal,) = ax.plot([], [], marker="*", ms=14, color="tab:green")
        self._scan = ax.scatter([], [], s=scan_size, c="tab:red", label="scan")
        self._people: list[Circle] = []
        (self._rollout,) = ax.plot(
            [],
            [],
            "-",
            color="deepskyblue",
            lw=2.5,
            solid_capstyle="round",
            zorder=7,
            label="DWA trajectory",
        )
        self._robot = ax.add_patch(Circle((0.0, 0.0), 1.0, color="tab:orange", zorder=5))
        self._heading = ax.arrow(0.0, 0.0, 0.5, 0.0, width=0.05, color="k", zorder=6)
        (self._local_goal,) = ax.plot(
            [], [], marker="x", ms=9, mew=2, color="tab:red", label="local goal"
        )
        (self._window,) = ax.plot([], [], "--", color="tab:orange", lw=1)
        self._inset = None  # the cost-map inset: built with the first cost-map
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self._legend, self._legend_labels = None, ()
        box_style = {"boxstyle": "round,pad=0.4", "facecolor": "white", "alpha": 0.9, "lw": 0.5}
        if self.zoom is None:
            self._text = ax.text(
                0.02,
                0.98,
                "",
                transform=ax.transAxes,
                va="top",
                ha="left",
                fontsize=7,
                family="monospace",
                bbox=box_style,
                zorder=10,
            )
        else:
            self._text = fig.text(
                0.635,
                0.445,
                "",
                va="top",
                ha="left",
                fontsize=8,
                family="monospace",
                bbox=box_style,
            )

    def _draw_costmap(
        self, world: World, cmap: LocalCostmap | None, env: int, traj: np.ndarray | None
    ) -> None:
        """The cost-map window's outline and the inset of its costs, with the robot and the
        rollout in the window's cell frame (or both hidden, without a cost-map)."""
        self._window.set_visible(cmap is not None)
        if self._inset is not None:
            self._inset.set_visible(cmap is not None)
        if cmap is None:
            return
        corners = cmap.cell_centers_world()[env]
        s = cmap.costs.shape[-1]
        box = corners[[0, 0, s - 1, s - 1, 0], [0, s - 1, s - 1, 0, 0]].cpu().numpy()
        self._window.set_data(box[:, 0], box[:, 1])
        costs = to_occupancy_grid(cmap.costs[env]).cpu().numpy()
        if self._inset is None:
            rect = (0.70, 0.72, 0.25, 0.2) if self.zoom is None else (0.635, 0.50, 0.33, 0.40)
            inset = self._fig.add_axes(rect)
            self._costs = inset.imshow(costs, origin="lower", cmap="magma", vmin=0, vmax=100)
            (self._inset_rollout,) = inset.plot([], [], "-", color="deepskyblue", lw=1.5)
            (self._inset_robot,) = inset.plot([], [], marker="o", ms=4, color="tab:orange")
            inset.set_title("local cost-map (0-100)", fontsize=7 if self.zoom is None else 8)
            inset.set_xticks([])
            inset.set_yticks([])
            self._inset = inset
        self._costs.set_data(costs)
        self._inset.set_xlim(-0.5, s - 0.5)
        self._inset.set_ylim(-0.5, s - 0.5)
        # imshow's cell centres are integers, so a continuous coordinate c is drawn at c - 0.5.
        b = cmap.costs.shape[0]
        me = cmap.world_to_window(world.robot.pos[:, None])[env, 0].cpu().numpy() - 0.5
        self._inset_robot.set_data([me[0]], [me[1]])
        if traj is not None:
            points = torch.as_tensor(traj, dtype=torch.float32, device=cmap.costs.device)
            cells = cmap.world_to_window(points[None].expand(b, -1, -1))[env].cpu().numpy()
            self._inset_rollout.set_data(cells[:, 0] - 0.5, cells[:, 1] - 0.5)
        self._inset_rollout.set_visible(traj is not None)

    def _set_legend(self) -> None:
        """The legend of the labelled artists shown in this frame (rebuilt when they change)."""
        shown = [
            a for a in (self._path, self._scan, self._rollout, self._local_goal) if a.get_visible()
        ]
        labels = tuple(a.get_label() for a in shown)
        if labels == self._legend_labels:
            return
        if self._legend is not None:
            self._legend.remove()
        if self.zoom is None:
            self._legend = self._ax.legend(shown, labels, loc="lower left", fontsize=7)
        else:
            self._legend = self._fig.legend(
                shown,
                labels,
                loc="lower right",
                bbox_to_anchor=(0.985, 0.015),
                fontsize=7,
                ncol=2,
            )
        self._legend_labels = labels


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
    """RGB image ``[H, W, 3]`` uint8 of environment ``env`` (one frame of a fresh
    :class:`WorldView`; see :meth:`WorldView.draw` for the arguments and ``zoom``). Drawing
    many frames, keep one view instead: it is several times faster."""
    view = WorldView(zoom, dpi)
    try:
        return view.draw(
            world, plan, cmap, local_goal, env, title, trajectory=trajectory, text=text
        )
    finally:
        view.close()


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
    view: WorldView | None = None,
) -> np.ndarray:
    """RGB frame ``[H, W, 3]`` uint8 of env ``index`` of a :class:`NavEnv`: the world, global
    path, cost-map and local goal, the DWA's chosen rollout of the last step (if any), and a box
    with the step, context, parameter set in force and ``cmd_vel``.

    ``zoom`` (m): half-width of a local view around the robot (fast, fixed frame size); None
    draws the whole map (the frame size depends only on the map, so it too is fixed over an
    episode). ``view``: a :class:`WorldView` of this ``zoom`` and ``dpi`` to draw with, kept
    by the caller from frame to frame (several times faster than a fresh one per frame).
    """
    if view is not None and (view.zoom, view.dpi) != (None if zoom is None else float(zoom), dpi):
        raise ValueError(
            f"render_env: the view draws zoom={view.zoom}, dpi={view.dpi}, "
            f"not zoom={zoom}, dpi={dpi}"
        )
    b = env.batch_size[0]
    if not 0 <= index < b:
        raise IndexError(f"env index {index} out of range for batch size {b}")
    # NavEnv keeps the last step's DWA result across resets: no rollout at an episode's start.
    fresh = env.last_dwa is None or int(env.step_count[index]) == 0
    trajectory = None if fresh else env.last_dwa.trajectory[index]
    args = (env.world, env.plan, env.costmap, _local_goal(env.plan, env.costmap), index, title)
    kwargs = {"trajectory": trajectory, "text": env_status_text(env, index)}
    if view is not None:
        return view.draw(*args, **kwargs)
    return render_world(*args, dpi, zoom=zoom, **kwargs)


def check_episode_path(path: str | Path) -> Path:
    """``path`` if :func:`save_episode` can write it (``.gif``; ``.mp4`` with imageio-ffmpeg),
    else a ``ValueError`` / ``RuntimeError`` saying what to do. Call it before a long rollout."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"save_episode: unsupported format {path.suffix!r}; use .gif or .mp4")
    _check_parent(path)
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
        # Each frame to 256 colours by Pillow's fast octree: ~5x faster than the median cut
        # Pillow applies to RGB frames itself, and the frames are flat colours but for the text.
        images = [Image.fromarray(f).quantize(256, method=Image.Quantize.FASTOCTREE) for f in stack]
        images[0].save(path, save_all=True, append_images=images[1:], duration=1000.0 / fps, loop=0)
    else:
        iio.imwrite(path, stack, plugin="FFMPEG", fps=fps, codec="libx264", macro_block_size=16)
    return path


def check_png_path(path: str | Path) -> Path:
    """``path`` if :func:`save_png` can write it (a ``.png`` whose folder is or can be made),
    else a ``ValueError``. Call it before the work that makes the image."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"save_png: {path}: write a .png (got {path.suffix or 'no suffix'!r})")
    _check_parent(path)
    return path


def _check_parent(path: Path) -> None:
    """A ``ValueError`` if ``path``'s folder cannot be made: a file stands on its way."""
    for folder in (path.parent, *path.parent.parents):
        if folder.exists():
            if not folder.is_dir():
                raise ValueError(f"{path}: cannot write it, {folder} is a file, not a folder")
            return


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB array to ``path`` (PNG)."""
    import imageio.v3 as iio

    path = check_png_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path
