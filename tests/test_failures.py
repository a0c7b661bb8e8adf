"""Failure classes of failed episodes (ptdrl/evaluation/failures.py) on hand-built traces."""

from __future__ import annotations

import csv
import math

import pytest
import torch
from conftest import SMALL_HOUSE, run_experiment

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.evaluation.failures import FailureRules, TraceRecorder, classify_failures, failure_table
from ptdrl.evaluation.rollout import rollout_episodes
from ptdrl.policies.fixed import FixedSetPolicy

DT, T = 0.1, 100  # 10 s episodes
RULES = FailureRules(
    stop_speed=0.05,
    person_range=1.0,
    stopped_share=0.25,
    window_s=5.0,
    oscillation_path=1.0,
    oscillation_progress=0.5,
)


def _episode(speed: list[float], gap: float, remaining0: float, closing: bool, circle: bool):
    """Positions [T+1, 2], speeds [T+1], gaps [T+1] and remaining lengths [T+1] of a robot that
    drives ``speed[t]`` m/s at step t: on a straight line (getting nearer the goal if
    ``closing``) or on a circle of radius 0.5 m."""
    pos, rem = [torch.zeros(2, dtype=torch.float64)], [remaining0]
    angle, x = 0.0, 0.0
    for v in speed:
        if circle:
            angle += v * DT / 0.5
            pos.append(torch.tensor([0.5 * math.sin(angle), 0.5 - 0.5 * math.cos(angle)]))
        else:
            x += v * DT
            pos.append(torch.tensor([x, 0.0]))
        rem.append(rem[-1] - v * DT if closing else rem[-1])
    return (
        torch.stack(pos),
        torch.tensor([0.0, *speed]),
        torch.full((T + 1,), gap),
        torch.tensor(rem),
    )


def _cases():
    stand = [0.0] * 60 + [0.3] * 40  # 6 s standing of 10
    return [
        # (outcome, collision kind, speeds, gap, remaining at start, closing, circle, class)
        ("success", "none", [0.5] * T, math.inf, 20.0, True, False, None),
        ("timeout", "none", stand, 0.5, 20.0, True, False, "blocked by a person"),
        ("timeout", "none", stand, math.inf, 20.0, True, False, "stuck, nobody near"),
        ("timeout", "none", [0.5] * T, math.inf, 20.0, False, True, "oscillation"),
        ("timeout", "none", [0.2] * T, math.inf, 20.0, True, False, "too slow"),
        (
            "collision",
            "person_into_standing_robot",
            [0.0] * T,
            0.0,
            20.0,
            True,
            False,
            "collision: person_into_standing_robot",
        ),
        ("timeout", "none", [0.0] * T, math.inf, math.inf, False, False, "unreachable"),
    ]


def _records_and_trace():
    cases = _cases()
    records, parts = [], []
    for i, (outcome, kind, speed, gap, rem0, closing, circle, _) in enumerate(cases):
        records.append(
            {
                "method": "default",
                "episode": i,
                "outcome": outcome,
                "collision_kind": kind,
                "steps": T,
            }
        )
        parts.append(_episode(speed, gap, rem0, closing, circle))
    pos, speed, gap, rem = (torch.stack([p[k] for p in parts], 1) for k in range(4))
    trace = {
        "pos": pos,
        "speed": speed,
        "gap": gap,
        "remaining": rem,
        "planner_ok": torch.ones(T + 1, len(cases), dtype=torch.bool),
    }
    return cases, records, trace


def test_each_failed_episode_gets_the_class_its_trace_calls_for():
    cases, records, trace = _records_and_trace()
    rows = classify_failures(records, trace, DT, RULES)
    expected = {i: c[-1] for i, c in enumerate(cases) if c[-1] is not None}
    assert {r["episode"]: r["failure"] for r in rows} == expected
    by_ep = {r["episode"]: r for r in rows}
    # hand figures: 60 steps of 0.1 s standing; half a metre of person gap throughout
    assert by_ep[1]["stopped_s"] == pytest.approx(6.0)
    assert by_ep[1]["stopped_near_person_s"] == pytest.approx(6.0)
    assert by_ep[2]["stopped_near_person_s"] == 0.0
    # the circle: 50 steps of 0.05 m in the 5 s window, on chords of a 0.5 m circle
    chord = 2 * 0.5 * math.sin(0.05 / 0.5 / 2)
    assert by_ep[3]["window_path_m"] == pytest.approx(50 * chord, rel=1e-6)
    assert by_ep[3]["window_progress_m"] == pytest.approx(0.0)
    # too slow: 50 steps of 0.02 m nearer the goal in the window, 2 m in all
    assert by_ep[4]["window_progress_m"] == pytest.approx(1.0)
    assert by_ep[4]["remaining_m"] == pytest.approx(18.0)


def test_the_failure_table_gives_each_class_its_share_of_the_episodes():
    cases, records, trace = _records_and_trace()
    rows = classify_failures(records, trace, DT, RULES)
    table = failure_table(rows, records, ["default"]).splitlines()
    head = [c.strip() for c in table[0].strip("|").split("|")]
    cells = [c.strip() for c in table[2].strip("|").split("|")]
    row = dict(zip(head, cells, strict=True))
    n = len(cases)
    assert row["episodes"] == str(n)
    assert row["success"] == f"{1 / n:.2f}"
    for cls in ("blocked by a person", "oscillation", "unreachable"):
        assert row[cls] == f"{1 / n:.2f}"
    assert row["collision: person_into_standing_robot"] == f"{1 / n:.2f}"


def test_failure_rules_are_checked_where_they_are_read():
    with pytest.raises(ValueError, match=r"failures\.stopped_share must be in \[0, 1\], got 2"):
        FailureRules(**{**RULES.__dict__, "stopped_share": 2.0})
    with pytest.raises(ValueError, match=r"failures\.window_s must be > 0"):
        FailureRules(**{**RULES.__dict__, "window_s": float("nan")})


def test_the_recorder_keeps_one_row_per_step_of_the_env_it_watches():
    cfg_steps = 6
    overrides = [
        *SMALL_HOUSE,
        "crowd.num_humans=2",
        "env.compile=false",
        f"env.episode.max_steps={cfg_steps}",
    ]
    env = make_nav_env(compose_config("nav", overrides), batch_size=2, seed=3)
    recorder = TraceRecorder()
    records, _ = rollout_episodes(env, FixedSetPolicy(0), "set 0", progress=False, on_step=recorder)
    tr = recorder.tensors()
    assert tr["pos"].shape == (cfg_steps + 1, 2, 2)
    for key in ("speed", "gap", "remaining", "planner_ok"):
        assert tr[key].shape == (cfg_steps + 1, 2)
    # the last row is the world after the last step
    torch.testing.assert_close(tr["pos"][-1], env.world.robot.pos)
    torch.testing.assert_close(tr["remaining"][-1], env.world.distance_to_goal())
    assert all(r["steps"] == cfg_steps for r in records)


def _fixed_sets_run(tmp):
    """experiments/fixed_sets.py on the small house, then again from its records."""
    common = [*SMALL_HOUSE, "env.compile=false", "crowd.num_humans=2"]
    first, again = tmp / "first", tmp / "again"
    run_experiment(
        "fixed_sets.py",
        *common,
        "episodes=3",
        "max_steps=40",
        'params.select=[default,"1"]',
        f"hydra.run.dir={first}",
    )
    records = first / "fixed_sets" / "episodes.csv"
    run_experiment("fixed_sets.py", *common, f"records={records}", f"hydra.run.dir={again}")
    return first / "fixed_sets", again / "fixed_sets"


@pytest.mark.background(run=_fixed_sets_run)
def test_fixed_sets_writes_the_failures_and_reads_them_back(background):
    first, again = background
    with (first / "episodes.csv").open(newline="") as f:
        episodes = list(csv.DictReader(f))
    with (first / "failures.csv").open(newline="") as f:
        failures = list(csv.DictReader(f))
    failed = {(r["method"], r["episode"]) for r in episodes if r["outcome"] != "success"}
    assert failed  # 40 steps (4 s) is too short to arrive
    assert {(r["method"], r["episode"]) for r in failures} == failed
    assert (first / "failures_default.png").is_file()
    table = (first / "table.md").read_text()
    assert "Failures by class" in table
    assert (again / "table.md").read_text() == table
