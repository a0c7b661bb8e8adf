"""Episode rendering: NavEnv frames (render_env) and GIF/MP4 writing (save_episode)."""

from __future__ import annotations

import math

import imageio.v3 as iio
import numpy as np
import pytest
import torch
from conftest import compose_config

from ptdrl.envs import render
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.render import ZOOM_FIGSIZE, render_env, render_world, save_episode
from ptdrl.envs.world.build import plan_fields, planning_clearance
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.envs.world.robot import RobotConfig


@pytest.fixture(scope="module")
def env(hospital):
    m, f = hospital
    cfg = compose_config("nav", ["crowd.num_humans=4"])
    return make_nav_env(cfg, batch_size=2, seed=0, occ_map=m, fields=f)


def _step(env, td, set_index: int):
    td["action"] = torch.full((2,), set_index, dtype=torch.long)
    return env.step(td)["next"]


def test_render_env_fixed_frame_size(env, tmp_path):
    td = env.reset()
    frames = [render_env(env, 1, zoom=3.0)]  # episode start: no DWA rollout drawn
    assert "no step yet" in render.env_status_text(env, 1)
    for k in (0, 5):
        td = _step(env, td, k)
        frames.append(render_env(env, 1, zoom=3.0))
    h, w = round(ZOOM_FIGSIZE[1] * 110), round(ZOOM_FIGSIZE[0] * 110)
    for frame in frames:
        assert frame.dtype == np.uint8 and frame.shape == (h, w, 3)
    assert not np.array_equal(frames[1], frames[2])  # the world moved on
    text = render.env_status_text(env, 1)
    assert f"set {env.param_sets.names[5]!r}" in text and "cmd_vel" in text
    assert f"step {int(env.step_count[1]):4d}" in text

    path = save_episode(frames, tmp_path / "ep.gif", fps=5)
    back = iio.imread(path, index=None)
    assert back.shape[:3] == (len(frames), h, w)


def test_whole_map_render_is_fixed_too(env):
    sizes, td = set(), env.reset()
    for _ in range(2):
        td = _step(env, td, 2)
        sizes.add(render_env(env, 0).shape)
    assert len(sizes) == 1 and sizes.pop()[2] == 3


def _room_env() -> tuple:
    """An empty 4.8 m x 2.4 m room with 0.4 m walls and two goal places 3.2 m apart, no humans:
    every feature is large in a zoomed frame and nothing overlaps by chance."""
    res, wall = 0.05, 8  # m per cell, wall thickness in cells
    h, w = 48 + 2 * wall, 96 + 2 * wall
    occ = np.ones((h, w), dtype=bool)
    occ[wall:-wall, wall:-wall] = False
    mid = h * res / 2
    places = {"west": (0.4 + 0.8, mid), "east": (0.4 + 4.0, mid)}
    room = OccupancyMap.from_occupancy(occ, res, (0.0, 0.0), "room", places)
    cfg = compose_config("nav", ["crowd.num_humans=0"])
    mc = dict(cfg["map"], num_goals=2, route_min_length=2.5, start_clearance=0.5)
    fields = plan_fields(room, mc, planning_clearance(mc, RobotConfig(**cfg["robot"])))
    env = make_nav_env(dict(cfg, map=mc), batch_size=1, seed=0, occ_map=room, fields=fields)
    return env, occ, res


def _pixel(x: float, y: float, center: tuple[float, float], half: float) -> tuple[int, int]:
    """(row, col) of world point (x, y) in a zoomed frame, by hand: the view is the square
    (0.6 in, 0.105 x 4.8 in) + 0.81 x 4.8 in on a 8 x 4.8 in figure at 110 dpi, showing
    center +- half in x and y; rows count from the top."""
    dpi, fh = 110, ZOOM_FIGSIZE[1]
    side = 0.81 * fh
    left, bottom = 0.6, 0.105 * fh
    px = (left + (x - center[0] + half) / (2 * half) * side) * dpi
    py = (bottom + (y - center[1] + half) / (2 * half) * side) * dpi
    return round(fh * dpi) - 1 - int(py), int(px)


def _rgb(hex_color: str) -> np.ndarray:
    return np.array([int(hex_color[i : i + 2], 16) for i in (1, 3, 5)])


def test_render_world_draws_robot_walls_and_goal_where_they_are():
    env, occ, res = _room_env()
    env.reset()
    half = 4.0
    # The old positional signature (world, plan, cost-map, local goal, env, title), zoomed.
    image = render_world(env.world, env.plan, env.costmap, None, 0, "title", zoom=half)
    assert image.dtype == np.uint8 and image.shape == (528, 880, 3)
    (rx, ry), th = env.world.robot.pos[0].tolist(), float(env.world.robot.heading[0])
    goal = env.plan.points[0, int(env.plan.lengths[0]) - 1].tolist()
    radius = env.world.robot_cfg.radius
    # The cost-map window's dashed outline (drawn over the map): keep probes 0.15 m from it.
    corners = env.costmap.cell_centers_world()[0]
    lo, hi = corners.reshape(-1, 2).min(0).values.tolist(), corners.reshape(-1, 2).max(0).values
    hi = hi.tolist()

    def off_outline(x, y):
        near_x = min(abs(x - lo[0]), abs(x - hi[0])) < 0.15 and lo[1] - 0.15 < y < hi[1] + 0.15
        near_y = min(abs(y - lo[1]), abs(y - hi[1])) < 0.15 and lo[0] - 0.15 < x < hi[0] + 0.15
        return not (near_x or near_y)

    def color(x, y):
        assert abs(x - rx) < half - 0.2 and abs(y - ry) < half - 0.2, "probe outside the view"
        assert off_outline(x, y), "probe on the cost-map outline"
        r, c = _pixel(x, y, (rx, ry), half)
        return image[r, c].astype(int)

    tol = 6
    # The robot: a tab:orange disc; probe half a radius behind its centre (the heading arrow
    # points forward from the centre).
    back = (rx - 0.5 * radius * math.cos(th), ry - 0.5 * radius * math.sin(th))
    assert np.abs(color(*back) - _rgb("#ff7f0e")).max() <= tol
    # The goal: a tab:green star at the plan's last point, the other place of the room.
    assert min(math.dist(goal, p) for p in ((1.2, 1.6), (4.4, 1.6))) < 0.1
    assert np.abs(color(*goal) - _rgb("#2ca02c")).max() <= tol
    # A wall: the middle of the west or the east wall (0.2 m from its inner face, where the
    # scan's dots lie), in the map's occupied gray; the free floor between is white.
    wall_gray = 0.3 / 1.3 * 255  # free = 1, occupied = 0 on a gray scale from -0.3 to 1
    for x in (0.2, 0.4 + 4.8 + 0.2):
        if off_outline(x, 1.6):
            assert occ[int(1.6 / res), int(x / res)]
            assert np.abs(color(x, 1.6) - wall_gray).max() <= 2
            break
    else:
        raise AssertionError("both wall probes lie on the cost-map outline")
    # The floor: white, probed 0.3 m from walls, robot, goal and the global path.
    path = env.plan.points[0, : int(env.plan.lengths[0])].tolist()
    floor = [
        (0.7 + 0.1 * i, 0.7 + 0.1 * j)
        for i in range(35)
        for j in range(11)
        if off_outline(0.7 + 0.1 * i, 0.7 + 0.1 * j)
        and min(math.dist((0.7 + 0.1 * i, 0.7 + 0.1 * j), p) for p in [*path, (rx, ry)]) > 0.3
    ]
    assert floor, "no probe on the floor"
    for x, y in floor[:: max(len(floor) // 5, 1)]:
        assert not occ[int(y / res), int(x / res)]
        assert (color(x, y) >= 250).all(), (x, y)


def test_save_episode_errors(tmp_path, monkeypatch):
    frame = np.zeros((32, 48, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="differ in size"):
        save_episode([frame, np.zeros((16, 48, 3), dtype=np.uint8)], tmp_path / "x.gif")
    with pytest.raises(ValueError, match="unsupported"):
        save_episode([frame], tmp_path / "x.avi")
    monkeypatch.setattr(render.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        save_episode([frame], tmp_path / "x.mp4")


def test_render_episode_config_composes():
    cfg = compose_config("render_episode", ["policy=random", "crowd.num_humans=3"])
    assert cfg["policy"] == "random" and cfg["crowd"]["num_humans"] == 3
    assert (cfg["steps"], cfg["every"], cfg["env_index"], cfg["zoom"]) == (300, 2, 0, 4.0)
    assert cfg["output"] == "episode.gif"
    assert cfg["env"]["episode"]["dt"] == compose_config("nav")["env"]["episode"]["dt"]


def test_a_kept_view_draws_what_a_fresh_figure_draws(env, hospital):
    """One WorldView over an episode start (no rollout, no legend entry for it), steps (a
    rollout) and a new start again, zoomed and whole-map: each frame equals the frame a fresh
    figure draws of the same state (nothing of an earlier frame stays in a later one)."""
    room, _, _ = _room_env()
    for zoom in (3.0, None):
        view = render.WorldView(zoom)
        td = env.reset()
        for k in (None, 0, 5, "reset", 2):
            if k == "reset":
                td = env.reset()
            elif k is not None:
                td = _step(env, td, k)
            kept = render_env(env, 1, zoom=zoom, view=view)
            assert np.array_equal(kept, render_env(env, 1, zoom=zoom)), (zoom, k)
        room.reset()  # another map: the view rebuilds itself
        assert np.array_equal(
            render_env(room, 0, zoom=zoom, view=view), render_env(room, 0, zoom=zoom)
        )
        view.close()
    with pytest.raises(ValueError, match=r"the view draws zoom=3\.0"):
        render_env(env, 0, zoom=4.0, view=render.WorldView(3.0))


def test_gif_colours_stay_close(env, tmp_path):
    """The GIF's 256-colour frames against the RGB frames: the flat colours exact up to a few
    levels, every pixel's error small."""
    td = env.reset()
    frames = []
    for k in (0, 3, 5):
        td = _step(env, td, k)
        frames.append(render_env(env, 0, zoom=3.0))
    back = iio.imread(save_episode(frames, tmp_path / "ep.gif", fps=5), index=None)[..., :3]
    error = np.abs(back.astype(int) - np.stack(frames).astype(int))
    assert back.shape == np.stack(frames).shape
    assert error.mean() < 2.0 and np.quantile(error.max(-1), 0.99) <= 16


def test_output_paths_are_checked_before_the_work(tmp_path):
    from ptdrl.envs.render import check_episode_path, check_png_path

    (tmp_path / "a_file").write_text("")
    assert (
        check_png_path(tmp_path / "new" / "deeper" / "x.png")
        == tmp_path / "new" / "deeper" / "x.png"
    )
    for bad, words in (
        (tmp_path / "x.txt", "write a .png"),
        (tmp_path / "x", "no suffix"),
        (tmp_path / "a_file" / "x.png", "a_file is a file, not a folder"),
    ):
        with pytest.raises(ValueError, match=words):
            check_png_path(bad)
    with pytest.raises(ValueError, match="a_file is a file, not a folder"):
        check_episode_path(tmp_path / "a_file" / "sub" / "x.gif")
    assert check_episode_path(tmp_path / "x.gif") == tmp_path / "x.gif"
