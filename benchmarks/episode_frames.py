"""Episode frames and GIFs: a fresh figure per frame against one kept WorldView, and the GIF write.

    python benchmarks/episode_frames.py [--frames 60] [--gif-frames 170] [--rounds 3]
        [hydra overrides of conf/nav.yaml]

Steps a NavEnv of 8 envs under set 0 and draws env 0 in the evaluation GIF's zoomed view (5 m)
after every step, twice per step: with a fresh figure (``render_env`` without a view) and with
one kept :class:`~ptdrl.envs.render.WorldView`, alternating, checking that both frames are equal.
Then writes ``--gif-frames`` of the frames to a GIF (``save_episode``). One torch thread. Prints
the median ms per frame of each way and the GIF's seconds, per round. In a checkout from before
the kept view (run it there with ``PYTHONPATH=<checkout>``), only the fresh figures and the GIF.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.render import render_env, save_episode

try:
    from ptdrl.envs.render import WorldView
except ImportError:  # a checkout from before the kept view: fresh figures and the GIF only
    WorldView = None

ZOOM = 5.0  # m, the evaluation GIF's half-width (ptdrl.evaluation.episode_gif)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--gif-frames", type=int, default=170)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    torch.set_num_threads(1)
    env = make_nav_env(compose_config("nav", args.overrides), batch_size=8, seed=0)
    td = env.reset()
    for r in range(1, args.rounds + 1):
        view = None if WorldView is None else WorldView(ZOOM)
        fresh, kept, frames = [], [], []
        for _ in range(args.frames):
            td["action"] = torch.zeros(8, dtype=torch.long)
            _, td = env.step_and_maybe_reset(td)
            t = time.perf_counter()
            frames.append(render_env(env, 0, zoom=ZOOM, title="PTDRL-8"))
            fresh.append(time.perf_counter() - t)
            if view is not None:
                t = time.perf_counter()
                frame = render_env(env, 0, zoom=ZOOM, title="PTDRL-8", view=view)
                kept.append(time.perf_counter() - t)
                if not np.array_equal(frame, frames[-1]):
                    raise SystemExit("a kept view drew another frame than a fresh figure")
        gif = [frames[i % len(frames)] for i in range(args.gif_frames)]
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            save_episode(gif, Path(tmp) / "episode.gif", fps=3.0)
            write = time.perf_counter() - t
        f = 1000 * statistics.median(fresh)
        line = f"round {r}: fresh figure {f:.1f} ms/frame"
        if kept:
            k = 1000 * statistics.median(kept)
            line += f", kept view {k:.1f} ms/frame ({f / k:.2f}x)"
        print(f"{line}; GIF of {args.gif_frames} frames written in {write:.2f} s", flush=True)


if __name__ == "__main__":
    main()
