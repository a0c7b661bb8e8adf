"""DWA local planner against independent references."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
import torch
from conftest import compose_config

from ptdrl.config import bind
from ptdrl.envs.navstack.costmap import CostmapConfig, LocalCostmap, inflate
from ptdrl.envs.navstack.dwa import DWAConfig, DWAPlanner, arc_points, velocity_samples
from ptdrl.envs.navstack.wavefront import UNREACHABLE, wavefront
from ptdrl.params import parameter_sets_from_config


@pytest.fixture(scope="module")
def cfgs():
    c = compose_config("nav", ["params=all"])
    dwa = bind(DWAConfig, c["dwa"], "dwa")
    cm = bind(CostmapConfig, c["costmap"], "costmap")
    sets = parameter_sets_from_config(c["params"])
    return dwa, cm, sets


def bfs(trav: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Textbook 4-connected BFS."""
    h, w = trav.shape
    dist = np.full((h, w), UNREACHABLE)
    q = deque()
    for r, c in zip(*np.nonzero(seeds & trav), strict=True):
        dist[r, c] = 0
        q.append((r, c))
    while q:
        r, c = q.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < h and 0 <= nc < w and trav[nr, nc] and dist[nr, nc] > dist[r, c] + 1:
                dist[nr, nc] = dist[r, c] + 1
                q.append((nr, nc))
    return dist


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_wavefront_equals_bfs(backend):
    rng = np.random.default_rng(0)
    trav = rng.random((6, 40, 40)) > 0.25
    seeds = rng.random((6, 40, 40)) > 0.997
    seeds[:, 20, 20] = True
    got = wavefront(torch.tensor(trav), torch.tensor(seeds), 200, backend).numpy()
    for b in range(6):
        assert (got[b] == bfs(trav[b], seeds[b])).all()
    # With few rounds, values are upper bounds of the exact distance (never optimistic).
    few = wavefront(torch.tensor(trav), torch.tensor(seeds), 2, backend).numpy()
    assert (few >= got).all()
    # Open space with one wall: two rounds are exact.
    open_ = np.ones((2, 40, 40), bool)
    open_[:, 10, 5:35] = False
    s = np.zeros_like(open_)
    s[:, 30, 20] = True
    two = wavefront(torch.tensor(open_), torch.tensor(s), 2, backend).numpy()
    assert (two[0] == bfs(open_[0], s[0])).all()


def test_wavefront_backends_agree_round_by_round():
    """The numba CPU kernel runs the torch version's sweeps: the same upper bounds after any
    number of rounds, for stacked fields (path and goal) on cost-map-like grids."""
    rng = np.random.default_rng(3)
    blobs = rng.random((5, 16, 16)) > 0.2
    trav = torch.tensor(blobs.repeat(4, 1).repeat(4, 2))  # [5, 64, 64], walls of 4-cell blocks
    seeds = torch.tensor(rng.random((2, 5, 64, 64)) > 0.998)
    seeds[:, :, 32, 32] = True
    for rounds in (1, 2, 3, 5, 50):
        a = wavefront(trav, seeds, rounds, "torch")
        assert torch.equal(wavefront(trav, seeds, rounds, "numba"), a), rounds


def test_arc_points_follow_the_unicycle_closed_form():
    # Reference: x = x0 + v/w (sin(th0 + w t) - sin th0), y = y0 - v/w (cos(th0 + w t) - cos th0),
    # and the straight line for w = 0; also a fine Euler integration for tiny w.
    v = torch.tensor([0.5, 1.2, 0.3, 0.0, 0.8, 0.6])
    w = torch.tensor([0.0, 1.3, -0.7, 1.0, 1e-7, -2.0])
    pos = torch.tensor([[1.0, 2.0], [0.0, 0.0], [-1.0, 3.0], [2.0, 2.0], [0.5, -0.5], [0.0, 1.0]])
    th = torch.tensor([0.3, -1.0, 2.5, 0.0, 1.0, -2.0])
    t = torch.linspace(0.0, 1.7, 18)
    got = arc_points(pos, th, v, w, t).double().numpy()
    vd, wd, pd, thd, td = (x.double().numpy() for x in (v, w, pos, th, t))
    for i in range(len(v)):
        if abs(wd[i]) > 1e-3:
            ang = thd[i] + wd[i] * td
            x = pd[i, 0] + vd[i] / wd[i] * (np.sin(ang) - np.sin(thd[i]))
            y = pd[i, 1] - vd[i] / wd[i] * (np.cos(ang) - np.cos(thd[i]))
        else:  # Euler with 10k sub-steps
            n = 10_000
            dt = td[-1] / n
            heading = thd[i] + wd[i] * dt * np.arange(n)
            xs = pd[i, 0] + np.concatenate([[0], np.cumsum(vd[i] * dt * np.cos(heading))])
            ys = pd[i, 1] + np.concatenate([[0], np.cumsum(vd[i] * dt * np.sin(heading))])
            k = np.round(td / dt).astype(int)
            x, y = xs[k], ys[k]
        assert np.allclose(got[i, :, 0], x, atol=1e-4) and np.allclose(got[i, :, 1], y, atol=1e-4)


def test_velocity_samples_follow_ros_velocity_iterator():
    lo = torch.tensor([-0.5, 0.0, 0.3, -1.0])
    hi = torch.tensor([0.5, 1.0, 0.3, -0.2])
    n = torch.tensor([4, 3, 5, 1])
    vals, ok = velocity_samples(lo, hi, n, with_zero=True)
    got = [sorted(vals[i][ok[i]].tolist()) for i in range(4)]
    assert got[0] == pytest.approx([-0.5, -1 / 6, 0.0, 1 / 6, 0.5])  # 0 inserted when straddled
    assert got[1] == pytest.approx([0.0, 0.5, 1.0])
    assert got[2] == pytest.approx([0.3])  # min == max: one sample
    assert got[3] == pytest.approx([-1.0, -0.2])  # at least 2 samples when min < max


def random_costmap(cm: CostmapConfig, b: int, seed: int, radius: float = 0.42) -> LocalCostmap:
    rng = np.random.default_rng(seed)
    s = cm.size_cells
    obstacles = torch.tensor(rng.random((b, s, s)) < 0.004)
    obstacles[:, 30, 36:46] = True  # a wall segment ahead of the robot
    costs, d_sq = inflate(obstacles, torch.full((b,), radius), cm, with_distance=True)
    centre = torch.full((b, 2), 1.5)
    return LocalCostmap(costs, torch.zeros(b, 2), torch.zeros(b), centre, cm.resolution, d_sq)


def independent_rollout(x, y, th, v, w, sim_time, n=2000):
    """Fine Euler integration of a constant twist (independent of the planner's arcs)."""
    pts = []
    dt = sim_time / n
    for _ in range(n + 1):
        pts.append((x, y))
        x, y, th = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt
    return np.array(pts)


@pytest.mark.parametrize("compile", [False, True])
def test_dwa_never_commands_a_rollout_through_a_lethal_cell(cfgs, compile):
    """Also with ``compile`` (env.compile: the rollouts' cell lookups compiled), which must pick
    the eager planner's commands."""
    dwa_cfg, cm, sets = cfgs
    planner = DWAPlanner(dwa_cfg, compile=compile)
    eager = DWAPlanner(dwa_cfg)
    b = 24
    checked = 0
    for seed in range(4):
        args = random_planning_inputs(cm, sets, b, seed)
        cmap, heading = args[0], args[2]
        res = planner.plan(*args)
        if compile:
            ref = eager.plan(*args)
            assert torch.equal(res.cmd_v, ref.cmd_v) and torch.equal(res.cmd_w, ref.cmd_w)
        for i in np.nonzero(res.valid.numpy())[0]:
            pts = independent_rollout(
                1.5,
                1.5,
                float(heading[i]),
                float(res.cmd_v[i]),
                float(res.cmd_w[i]),
                dwa_cfg.sim_time,
            )
            cells = np.floor(pts / cm.resolution).astype(int)
            inside = ((cells >= 0) & (cells < cm.size_cells)).all(1)
            assert inside.all(), "a chosen rollout leaves the window"
            c = cmap.costs[i].numpy()[cells[:, 1], cells[:, 0]]
            assert (c < 254).all(), f"env {i}: rollout crosses a lethal cell"
            checked += 1
    assert checked > 50


def random_planning_inputs(cm: CostmapConfig, sets, b: int, seed: int) -> tuple:
    """``DWAPlanner.plan``'s arguments for ``b`` robots at the centre of random cost-maps, with
    random headings, speeds, goals (a straight path to each) and parameter sets."""
    cmap = random_costmap(cm, b, seed)
    rng = np.random.default_rng(100 + seed)
    pos = torch.full((b, 2), 1.5)
    heading = torch.tensor(rng.uniform(-math.pi, math.pi, b), dtype=torch.float32)
    v = torch.tensor(rng.uniform(0.0, 0.6, b), dtype=torch.float32)
    w = torch.tensor(rng.uniform(-0.5, 0.5, b), dtype=torch.float32)
    goal = torch.tensor(rng.uniform(0.2, 2.8, (b, 2)), dtype=torch.float32)
    path = torch.linspace(0, 1, 20)[None, :, None] * (goal - pos)[:, None] + pos[:, None]
    params = sets.table[torch.tensor(rng.integers(0, len(sets), b))]
    valid = torch.ones(b, 20, dtype=torch.bool)
    return cmap, pos, heading, v, w, path, valid, goal, params, torch.zeros(b, dtype=torch.long)


def env_alone(args: tuple, i: int) -> tuple:
    """The planner's arguments of env ``i`` alone (a batch of one)."""
    cmap, *rest = args
    one = LocalCostmap(
        cmap.costs[i : i + 1],
        cmap.origin[i : i + 1],
        cmap.yaw[i : i + 1],
        cmap.center[i : i + 1],
        cmap.resolution,
        cmap.distance_sq[i : i + 1],
    )
    return (one, *(x[i : i + 1] for x in rest))


@pytest.mark.parametrize("compile", [False, True])
def test_batched_planning_equals_planning_each_env_alone(cfgs, compile):
    """Each env's command, cost and rollout times are exactly those it gets in a batch of its
    own: they do not depend on the other envs' parameter sets or speeds (the rollouts' point
    count once followed the batch's fastest sample, and changed ~1 % of the commands)."""
    dwa_cfg, cm, sets = cfgs
    planner = DWAPlanner(dwa_cfg, compile=compile)
    compared = 0
    for seed in range(6):
        args = random_planning_inputs(cm, sets, 24, seed)
        batched = planner.plan(*args)
        for i in range(24):
            alone = planner.plan(*env_alone(args, i))
            assert torch.equal(alone.cmd_v[0], batched.cmd_v[i]), (seed, i)
            assert torch.equal(alone.cmd_w[0], batched.cmd_w[i]), (seed, i)
            assert torch.equal(alone.cost[0], batched.cost[i]), (seed, i)
            assert int(alone.num_samples[0]) == int(batched.num_samples[i])
            n = alone.times.shape[1]
            assert torch.equal(alone.times[0], batched.times[i, :n])
            assert (batched.times[i, n:] == dwa_cfg.sim_time).all()
            compared += 1
    assert compared == 144


def test_recovery_rotates_then_stops(cfgs):
    dwa_cfg, cm, sets = cfgs
    planner = DWAPlanner(dwa_cfg)
    # Robot boxed in: every cell around it is inscribed.
    costs = torch.full((1, cm.size_cells, cm.size_cells), 253, dtype=torch.uint8)
    cmap = LocalCostmap(
        costs, torch.zeros(1, 2), torch.zeros(1), torch.full((1, 2), 1.5), cm.resolution
    )
    args = (
        torch.full((1, 2), 1.5),
        torch.zeros(1),
        torch.zeros(1),
        torch.zeros(1),
        torch.full((1, 3, 2), 1.5),
        torch.ones(1, 3, dtype=torch.bool),
        torch.tensor([[2.5, 1.5]]),
        sets.table[:1],
    )
    streak = torch.zeros(1, dtype=torch.long)
    cmds = []
    for _ in range(dwa_cfg.recovery_rotate_steps + 3):
        res = planner.plan(cmap, *args, streak)
        streak = res.fail_streak
        assert not bool(res.valid[0])
        cmds.append((float(res.cmd_v[0]), float(res.cmd_w[0])))
    assert cmds[0] == (0.0, dwa_cfg.recovery_rotate_vel)
    assert cmds[dwa_cfg.recovery_rotate_steps - 1] == (0.0, dwa_cfg.recovery_rotate_vel)
    assert cmds[-1] == (0.0, 0.0)
    assert int(streak[0]) == dwa_cfg.recovery_rotate_steps + 3


def test_open_space_goal_ahead_drives_forward(cfgs):
    dwa_cfg, cm, sets = cfgs
    planner = DWAPlanner(dwa_cfg)
    costs = torch.zeros(1, cm.size_cells, cm.size_cells, dtype=torch.uint8)
    cmap = LocalCostmap(
        costs, torch.zeros(1, 2), torch.zeros(1), torch.full((1, 2), 1.5), cm.resolution
    )
    path = torch.stack([torch.linspace(1.5, 2.9, 15), torch.full((15,), 1.5)], -1)[None]
    res = planner.plan(
        cmap,
        torch.full((1, 2), 1.5),
        torch.zeros(1),
        torch.tensor([0.5]),
        torch.zeros(1),
        path,
        torch.ones(1, 15, dtype=torch.bool),
        torch.tensor([[2.85, 1.5]]),
        sets.table[sets.names.index("default")][None],
        torch.zeros(1, dtype=torch.long),
    )
    assert bool(res.valid[0])
    assert float(res.cmd_v[0]) >= 0.5 - 1e-6 and abs(float(res.cmd_w[0])) < 0.2


def test_the_numba_wavefront_keeps_torchs_thread_count():
    """Numba's first parallel call would set torch's intra-op threads to all cores."""
    from ptdrl.envs.navstack.wavefront_cpu import wavefront_cpu

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        dist = torch.full((1, 2, 16, 16), 1000, dtype=torch.int16)
        dist[..., 8, 8] = 0
        wavefront_cpu(dist, torch.ones(2, 16, 16, dtype=torch.bool), 4, 50)
        assert torch.get_num_threads() == 1
        assert int(dist[0, 0, 8, 9]) < 1000  # it did run
    finally:
        torch.set_num_threads(before)
