"""The step invariants (ptdrl/envs/invariants.py): each check flags a hand-placed violation and
nothing else, and random play with auto-reset breaks none of them: a short version in the quick
suite, and ``benchmarks/invariants.py``'s 204,800 env-steps in a test marked long, which
``.ci/run`` runs after the suite (issue 20, item 4)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import REPO, compose_config

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.invariants import INVARIANTS, StepInvariants, random_play


@pytest.fixture(scope="module")
def stepped(hospital):
    """A NavEnv of 6 envs with 2 humans each, after one real step: (env, its ``next``)."""
    occ, fields = hospital
    cfg = compose_config("nav", ["crowd.num_humans=2", "env.compile=false"])
    env = make_nav_env(cfg, batch_size=6, seed=0, occ_map=occ, fields=fields)
    td = env.reset()
    td["action"] = torch.zeros(6, dtype=torch.long)
    return env, env.step(td)["next"]


def _deepest_wall_point(occ) -> torch.Tensor:
    """The centre of the occupied cell deepest inside a wall (signed distance < 0)."""
    rows, cols = torch.nonzero(torch.as_tensor(occ.occupied).reshape(occ.shape), as_tuple=True)
    xy = torch.stack(
        [
            occ.origin[0] + (cols + 0.5) * occ.resolution,
            occ.origin[1] + (rows + 0.5) * occ.resolution,
        ],
        -1,
    ).float()
    sdf = occ.distance(xy)[0]
    return xy[int(sdf.argmin())]


def test_each_check_flags_its_hand_placed_violation_only(stepped):
    env, nxt = stepped
    world = env.world
    r_robot = world.robot_cfg.radius
    free = world.fields.goals  # goal places: free space, far from walls
    wall = _deepest_wall_point(world.map)
    assert float(world.map.distance(wall[None])[0]) < -0.05
    # Every env: its robot on a goal place at rest, its two humans 3 m and 6 m east-ish of it
    # (on free goal places too), so that only what is placed below is wrong.
    for e in range(6):
        world.robot.pos[e] = free[e % len(free)]
    world.robot.v.zero_()
    world.robot.w.zero_()
    checker = StepInvariants(env)
    far = free[(torch.arange(6)[:, None] + torch.tensor([[1, 2]])) % len(free)]
    world.crowd.pos[:] = far.float()
    world.crowd.radius[:] = 0.25
    nxt = nxt.clone()
    nxt["collision"][:] = False
    # env 1: a human's centre inside a wall; env 2: the two humans 0.2 m apart (radii 0.25:
    # closer than half the sum, 0.25); env 3: a human 8 cm into the robot's body (> 5 cm); env 4:
    # the robot's centre in a wall; env 5: the robot faster than the fastest set.
    world.crowd.pos[1, 0] = wall
    world.crowd.pos[2, 1] = world.crowd.pos[2, 0] + torch.tensor([0.2, 0.0])
    world.crowd.pos[3, 0] = world.robot.pos[3] + torch.tensor([r_robot + 0.25 - 0.08, 0.0])
    world.robot.pos[4] = wall
    world.robot.v[5] = checker.v_limit + 0.01  # also faster than acc_lim_x * dt in one step
    nxt["scan"][0, 0] = math.nan
    bad = checker.check(nxt)
    want = {
        "human_in_wall": [1],
        "humans_overlap": [2],
        "robot_human_overlap": [3],
        "robot_in_wall": [4],
        "speed": [5],
    }
    for name, envs in want.items():
        assert torch.nonzero(bad[name]).flatten().tolist() == envs, name
    keys = list(env.observation_spec.keys(True, True))
    assert [keys[i] for i in torch.nonzero(bad["observation"]).flatten()] == ["scan"]
    assert checker.counts == {"observation": 1, **{k: 1 for k in want}}
    assert set(checker.counts) == set(INVARIANTS)
    # A reported collision excuses the robot's overlaps (the episode ends there), not the others.
    nxt["collision"][:] = True
    world.robot.v[5] = 0.0
    checker.mark()
    bad = checker.check(nxt)
    assert not bad["robot_in_wall"].any() and not bad["robot_human_overlap"].any()
    assert bad["human_in_wall"].tolist() == [e == 1 for e in range(6)]


def test_a_4cm_overlap_and_a_speed_change_within_the_limits_pass(stepped):
    env, nxt = stepped
    world = env.world
    checker = StepInvariants(env)
    world.robot.pos[0] = world.fields.goals[0]
    world.crowd.pos[0] = world.fields.goals[1:3].float()
    world.crowd.pos[0, 0] = world.robot.pos[0] + torch.tensor([world.robot_cfg.radius + 0.21, 0.0])
    world.crowd.radius[0] = 0.25  # 4 cm overlap: inside the 5 cm tolerance
    dv = 0.9 * world.robot_cfg.acc_lim_x * env.episode_cfg.dt
    world.robot.v[0] = checker._v[0] + dv
    nxt = nxt.clone()
    nxt["collision"][:] = False
    bad = checker.check(nxt)
    assert not bad["robot_human_overlap"][0] and not bad["speed"][0]
    world.robot.v[0] = checker._v[0] + 2.5 * dv / 0.9  # faster than acc_lim_x allows
    assert checker.check(nxt)["speed"][0]


def test_random_play_with_auto_reset_breaks_no_invariant(hospital):
    """16 envs x 80 steps in the procedural hospital, 20 humans, random set switching; episodes
    of at most 30 steps, so that every env is reset (auto-reset) on the way. (The AWS hospital
    too, and 204,800 env-steps: benchmarks/invariants.py.)"""
    overrides = ["crowd.num_humans=20", "env.compile=false", "env.episode.max_steps=30"]
    occ, fields = hospital
    env = make_nav_env(compose_config("nav", overrides), 16, seed=1, occ_map=occ, fields=fields)
    resets = []
    checker = random_play(env, 80, seed=1, on_step=lambda _: resets.append(env.step_count == 0))
    report = checker.report()
    assert report["env_steps"] == 16 * 80 and bool(torch.stack(resets).sum(0).min() >= 2)
    assert report["violations"] == dict.fromkeys(INVARIANTS, 0), report


ENVS, STEPS = 256, 400  # per map: 102,400 env-steps, 204,800 over the two maps
MAX_STEPS = 250  # episodes cut at 250 steps: every env is reset (auto-reset) at least once


def _invariants_benchmark(tmp: Path) -> tuple[int, list[dict], str]:
    """``benchmarks/invariants.py`` on the procedural and the AWS hospital (20 humans, random set
    switching, auto-reset): its exit status, its per-map JSON reports and its stderr's tail."""
    cmd = [sys.executable, str(REPO / "benchmarks" / "invariants.py")]
    cmd += ["--envs", str(ENVS), "--steps", str(STEPS), f"env.episode.max_steps={MAX_STEPS}"]
    out = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
    reports = [json.loads(ln) for ln in out.stdout.splitlines() if ln.startswith("{")]
    return out.returncode, reports, out.stderr[-3000:]


@pytest.mark.slow
@pytest.mark.long  # (~2.3 min of a core: .ci/run runs it after the suite)
@pytest.mark.background(run=_invariants_benchmark)
def test_204800_env_steps_of_random_play_in_both_hospitals_break_no_invariant(background):
    rc, reports, err = background
    assert [r["map"] for r in reports] == ["hospital", "aws_hospital"], err
    for report in reports:
        assert report["env_steps"] == ENVS * STEPS
        assert report["violations"] == dict.fromkeys(INVARIANTS, 0), report
        assert report["episodes"] >= ENVS, report  # every env was reset on the way
    assert rc == 0, err
