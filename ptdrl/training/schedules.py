"""Exploration (ε) and importance-sampling (β) schedules of the DDQN stage.

TorchRL's ``EGreedyModule`` anneals ε linearly per call; the reference code decays it
exponentially per *episode* (``0.01 + 0.99 exp(-episode / 500)``), which a per-call counter
cannot express, so the trainer computes ε here and writes it into the module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SCHEDULES = ("exp_episodes", "exp_frames", "linear_frames")


@dataclass(frozen=True)
class EpsilonSchedule:
    """ε as a function of the episodes finished and the frames collected so far.

    * ``exp_episodes``: ``end + (start - end) exp(-episodes / decay)`` (the reference code:
      start 1, end 0.01, decay 500 episodes);
    * ``exp_frames``: the same with frames in place of episodes;
    * ``linear_frames``: from ``start`` to ``end`` linearly over ``decay`` frames, then ``end``.
    """

    kind: str
    start: float
    end: float
    decay: float

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULES:
            raise ValueError(f"exploration.schedule must be one of {SCHEDULES}, got {self.kind!r}")
        if not (0.0 <= self.end <= 1.0 and 0.0 <= self.start <= 1.0):
            raise ValueError(f"exploration ε must lie in [0, 1], got {self.start} -> {self.end}")
        if self.decay <= 0:
            raise ValueError(f"exploration.decay must be > 0, got {self.decay}")

    def __call__(self, episodes: int, frames: int) -> float:
        if self.kind == "exp_episodes":
            return self.end + (self.start - self.end) * math.exp(-episodes / self.decay)
        if self.kind == "exp_frames":
            return self.end + (self.start - self.end) * math.exp(-frames / self.decay)
        frac = min(frames / self.decay, 1.0)
        return self.start + (self.end - self.start) * frac


def linear_anneal(start: float, end: float, progress: float) -> float:
    """``start`` -> ``end`` linearly as ``progress`` goes 0 -> 1 (clipped): PER's β."""
    return start + (end - start) * min(max(progress, 0.0), 1.0)
