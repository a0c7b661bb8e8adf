"""Episode rendering: NavEnv frames (render_env) and GIF/MP4 writing (save_episode)."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest
import torch
from conftest import compose_config

from ptdrl.envs import render
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.render import ZOOM_FIGSIZE, render_env, render_world, save_episode


@pytest.fixture(scope="module")
def env():
    return make_nav_env(compose_config("nav", ["crowd.num_humans=4"]), batch_size=2, seed=0)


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


def test_render_world_old_signature(env):
    image = render_world(env.world, env.plan, env.costmap, None, 0, "title")
    assert image.dtype == np.uint8 and image.ndim == 3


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
