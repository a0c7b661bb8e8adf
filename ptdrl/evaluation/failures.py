"""Why an episode failed: each collision and time-out put into one class, from per-step traces.

A collision keeps the class of its contact (who moved, :data:`COLLISION_KINDS`). A time-out is
classified by what the robot did until the time ran out (thresholds in :class:`FailureRules`,
``conf/fixed_sets.yaml``, ``failures``):

* ``unreachable``: the goal had no finite path from the start;
* ``blocked by a person``: the robot stood (speed under ``stop_speed``) for more than
  ``stopped_share`` of the episode, mostly with a person within ``person_range`` of its body;
* ``stuck, nobody near``: the same, with nobody near (a door, speckle, a narrow gap);
* ``oscillation``: it kept moving but, over the last ``window_s`` seconds, drove more than
  ``oscillation_path`` metres while getting less than ``oscillation_progress`` metres nearer the
  goal along its path;
* ``too slow``: none of these: it was still progressing when time ran out.

:class:`TraceRecorder` is an ``on_step`` hook for
:func:`~ptdrl.evaluation.rollout.rollout_episodes` that keeps what the rules need.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from ptdrl.config import require

if TYPE_CHECKING:
    from tensordict import TensorDictBase

    from ptdrl.envs.nav_env import NavEnv

TIMEOUT_CLASSES = (
    "unreachable",
    "blocked by a person",
    "stuck, nobody near",
    "oscillation",
    "too slow",
)


@dataclass(frozen=True)
class FailureRules:
    """Thresholds of the time-out classes (module docstring); units m, s, m/s. Defaults in
    ``conf/fixed_sets.yaml`` (``failures``)."""

    stop_speed: float
    person_range: float
    stopped_share: float
    window_s: float
    oscillation_path: float
    oscillation_progress: float

    def __post_init__(self) -> None:
        positive = ("stop_speed", "person_range", "window_s", "oscillation_path")
        checks = {name: (getattr(self, name) > 0.0, "> 0") for name in positive}
        checks["stopped_share"] = (0.0 <= self.stopped_share <= 1.0, "in [0, 1]")
        checks["oscillation_progress"] = (self.oscillation_progress >= 0.0, ">= 0 m")
        require("failures", self, checks)


class TraceRecorder:
    """``on_step(nav, next, t)`` hook: per step, the robot's position ``pos [T, B, 2]`` (m), its
    speed ``speed [T, B]`` (m/s), the gap to the nearest person ``gap [T, B]`` (m, inf without
    people), the remaining path length to the goal ``remaining [T, B]`` (m) and whether the DWA
    found a valid trajectory ``planner_ok [T, B]``. Step 0 is the state after the reset."""

    def __init__(self) -> None:
        self._steps: dict[str, list[torch.Tensor]] = {
            k: [] for k in ("pos", "speed", "gap", "remaining", "planner_ok")
        }

    def __call__(self, nav: NavEnv, nxt: TensorDictBase | None, t: int) -> None:
        w = nav.world
        ok = torch.ones_like(w.robot.v, dtype=torch.bool)
        if nxt is not None:
            ok = ~nxt["planner_failed"].reshape(-1)
        step = {
            "pos": w.robot.pos,
            "speed": w.robot.v.abs(),
            "gap": w.nearest_human_distance(),
            "remaining": w.distance_to_goal(),
            "planner_ok": ok,
        }
        for key, value in step.items():
            self._steps[key].append(value.detach().clone().cpu())

    def tensors(self) -> dict[str, torch.Tensor]:
        """The recorded steps stacked time-major (``[T + 1, B, ...]``)."""
        return {k: torch.stack(v) for k, v in self._steps.items()}


def classify_failures(
    records: Sequence[dict], trace: dict[str, torch.Tensor], dt: float, rules: FailureRules
) -> list[dict]:
    """One row per failed episode of ``records`` (the rollout's, env ``i`` = record ``i``) with
    its ``failure`` class and the figures behind it: ``stopped_s`` (time standing),
    ``stopped_near_person_s``, ``planner_failed_s``, ``window_path_m`` and
    ``window_progress_m`` (over the last ``rules.window_s`` s), ``remaining_m`` (path left at the
    end), ``start_remaining_m`` and the end position ``end_x``, ``end_y``. ``trace``: a
    :class:`TraceRecorder`'s tensors; ``dt`` (s) the control period."""
    window = max(1, round(rules.window_s / dt))
    rows = []
    for i, rec in enumerate(records):
        if rec["outcome"] == "success":
            continue
        n = int(rec["steps"])
        pos = trace["pos"][: n + 1, i].double()
        speed = trace["speed"][1 : n + 1, i]
        gap = trace["gap"][1 : n + 1, i]
        remaining = trace["remaining"][: n + 1, i].double()
        stopped = speed < rules.stop_speed
        near = gap < rules.person_range
        lo = max(0, n - window)
        path = float((pos[lo + 1 :] - pos[lo:-1]).norm(dim=-1).sum())
        progress = float(remaining[lo] - remaining[-1])
        row = {
            "method": rec["method"],
            "episode": rec["episode"],
            "outcome": rec["outcome"],
            "stopped_s": float(stopped.sum()) * dt,
            "stopped_near_person_s": float((stopped & near).sum()) * dt,
            "planner_failed_s": float((~trace["planner_ok"][1 : n + 1, i]).sum()) * dt,
            "window_path_m": path,
            "window_progress_m": progress,
            "start_remaining_m": float(remaining[0]),
            "remaining_m": float(remaining[-1]),
            "end_x": float(pos[-1, 0]),
            "end_y": float(pos[-1, 1]),
        }
        row["failure"] = _failure_class(rec, row, n * dt, rules)
        rows.append(row)
    return rows


def _failure_class(rec: dict, row: dict, duration_s: float, rules: FailureRules) -> str:
    if rec["outcome"] == "collision":
        return f"collision: {rec.get('collision_kind', 'unknown')}"
    if not math.isfinite(row["start_remaining_m"]):
        return "unreachable"
    if row["stopped_s"] > rules.stopped_share * duration_s:
        near = row["stopped_near_person_s"] > 0.5 * row["stopped_s"]
        return "blocked by a person" if near else "stuck, nobody near"
    if (
        row["window_path_m"] > rules.oscillation_path
        and row["window_progress_m"] < rules.oscillation_progress
    ):
        return "oscillation"
    return "too slow"


def failure_table(
    rows: Sequence[dict], records: Sequence[dict], methods: Sequence[str], label: str = "set"
) -> str:
    """Markdown: per method, the episodes, the success rate and the share of episodes in each
    failure class (time-out classes, then the collision kinds that occurred)."""
    kinds = sorted({r["failure"] for r in rows if r["failure"].startswith("collision")})
    classes = list(TIMEOUT_CLASSES) + kinds
    head = [label, "episodes", "success", *classes]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for name in methods:
        n = sum(r["method"] == name for r in records)
        ok = sum(r["method"] == name and r["outcome"] == "success" for r in records)
        mine = [r for r in rows if r["method"] == name]
        cells = [f"{sum(r['failure'] == c for r in mine) / max(n, 1):.2f}" for c in classes]
        lines.append("| " + " | ".join([name, str(n), f"{ok / max(n, 1):.2f}", *cells]) + " |")
    return "\n".join(lines)
