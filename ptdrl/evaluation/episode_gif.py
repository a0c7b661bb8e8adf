"""The evaluation's episode GIF: one env of one method, rendered while that method is rolled out
(:class:`GifRecorder` as ``rollout_episodes``' ``on_step``), or by a rollout of its own when
the method's records came from the rollout cache (:func:`record_episode_gif`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ptdrl.envs.nav_env import NavEnv
from ptdrl.envs.render import WorldView, render_env, save_episode


@dataclass(frozen=True)
class EpisodeGif:
    """A GIF of env ``index`` of method ``method`` at ``path``, with at most ``max_frames``
    frames after the first (every k-th step, k = ceil(max_steps / max_frames), and the last)."""

    method: str
    path: Path
    index: int
    max_frames: int


class GifRecorder:
    """Renders env ``gif.index`` of a rollout (``__call__(nav, next, t)``, after reset with
    ``next=None, t=0`` and after every step ``t``) until its episode ends; :meth:`save` writes
    the GIF. Its frames are drawn by one :class:`WorldView` (a zoomed view of 5 m)."""

    def __init__(self, gif: EpisodeGif, title: str) -> None:
        self.gif, self.title = gif, title
        self.view = WorldView(zoom=5.0)
        self.frames: list[np.ndarray] = []
        self.every, self.dt, self.ended = 1, 0.1, False

    def __call__(self, nav: NavEnv, nxt: TensorDictBase | None, t: int) -> None:
        index = self.gif.index
        if nxt is None:  # the reset
            max_steps = int(nav.episode_max_steps[index])
            self.every = max(1, math.ceil(max_steps / self.gif.max_frames))
            self.dt, self.frames, self.ended = nav.episode_cfg.dt, [], False
        elif self.ended:
            return
        else:
            self.ended = bool(nxt["done"].reshape(-1)[index])
            if not (self.ended or t % self.every == 0):
                return
        self.frames.append(render_env(nav, index, self.view.zoom, self.title, view=self.view))

    def save(self) -> Path:
        self.view.close()
        return save_episode(self.frames, self.gif.path, fps=1.0 / (self.dt * self.every))


def record_episode_gif(env, policy, gif: EpisodeGif, title: str) -> Path:
    """Roll ``policy`` out in ``env`` (a NavEnv or a TransformedEnv of one, fresh) until env
    ``gif.index``'s episode ends, and write its GIF."""
    from ptdrl.evaluation.rollout import nav_env_of

    nav = nav_env_of(env)
    recorder = GifRecorder(gif, title)
    max_steps = int(nav.episode_max_steps[gif.index])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        td = env.reset()
        recorder(nav, None, 0)
        for t in range(1, max_steps + 1):
            td = env.step(policy(td))["next"]
            recorder(nav, td, t)
            if recorder.ended:
                break
    return recorder.save()
