"""The evaluation's episode GIF: one env of one method, captured while that method is rolled out
(:class:`GifRecorder` as ``rollout_episodes``' ``on_step``) and drawn afterwards, or by a rollout
of its own when the method's records came from the rollout cache (:func:`record_episode_gif`).

Capturing a frame copies a few small tensors; drawing it takes ~0.1 s (matplotlib), ~20 s for an
episode's GIF. So a worker process that rolls the method out only captures the frames, and the
evaluation's main process, which waits for the workers, draws and writes the GIF
(``run_evaluation``) while the other methods are still being rolled out."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ptdrl.envs.nav_env import NavEnv
from ptdrl.envs.render import EnvFrame, capture_env, render_frame, save_episode
from ptdrl.envs.world.maps import OccupancyMap


@dataclass(frozen=True)
class EpisodeGif:
    """A GIF of env ``index`` of method ``method`` at ``path``, with at most ``max_frames``
    frames after the first (every k-th step, k = ceil(max_steps / max_frames), and the last)."""

    method: str
    path: Path
    index: int
    max_frames: int


class GifRecorder:
    """Captures env ``gif.index`` of a rollout (``__call__(nav, next, t)``, after reset with
    ``next=None, t=0`` and after every step ``t``) until its episode ends, as
    :class:`~ptdrl.envs.render.EnvFrame` copies (picklable: a worker can return the recorder);
    :meth:`save` draws them on the map and writes the GIF."""

    def __init__(self, gif: EpisodeGif, title: str) -> None:
        self.gif, self.title = gif, title
        self.frames: list[EnvFrame] = []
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
        self.frames.append(capture_env(nav, index))

    def save(self, occ_map: OccupancyMap) -> Path:
        """Draw the captured frames on ``occ_map`` (the rollout's map) and write the GIF."""
        images = [render_frame(f, occ_map, zoom=5.0, title=self.title) for f in self.frames]
        return save_episode(images, self.gif.path, fps=1.0 / (self.dt * self.every))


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
    return recorder.save(nav.world.map)
