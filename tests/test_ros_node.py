"""The ROS 1 node (ptdrl/ros): its ROS-free logic without ROS (OccupancyGrid -> the tuner's
array, geometry and stale fallback, change detection, the reconfigure values); then, where
roscore and rospy are installed, the node (``python -m ptdrl.ros.node``) against a real roscore,
a stand-in move_base (tests/ros_standin.py: dynamic_reconfigure servers that record every call)
and a player of a recorded simulator episode (tests/ros_player.py): its choices are the offline
Tuner's on the same inputs, it reconfigures with the right names, types and values only on a
change of set, and falls back when its input goes stale or has another geometry."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import yaml
from conftest import SMALL_HOUSE, compose_config
from torchrl.envs.utils import ExplorationType, set_exploration_type

import ptdrl.ros as ptdrl_ros
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
from ptdrl.modules.vae import ConvVAE, save_vae
from ptdrl.params import PARAM_NAMES
from ptdrl.policies.learned import CHECKPOINT, load_q_actor
from ptdrl.ros.logic import (
    DWA_NAMES,
    INFLATION_NAMES,
    PARAMS,
    Costmap,
    Geometry,
    TunerLoop,
    fallback_index,
    grid_from_occupancy,
    name_map,
    resample_grid,
    ros_config,
)
from ptdrl.stages.ddqn import STAGE_KEYS
from ptdrl.training.ddqn import DDQNConfig, DDQNTrainer
from ptdrl.tuner.env import load_world_model, make_tuner_env
from ptdrl.tuner.inference import Tuner, tuner_record

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
LAUNCH = REPO / "ptdrl" / "ros" / "launch" / "ptdrl_tuner.launch"
WAIT_S = 120.0  # every wait on a subprocess: a loaded 2-core machine is slow, never wrong


# --- the logic, without ROS -------------------------------------------------------------------


class FakeTuner:
    """Tuner's interface with a choice set by the test (``pick``); records its calls."""

    names = ("fast", "slow", "mid")
    table = np.array(
        [
            [1.5, 1.0, 10, 20, 0.1, 32, 24, 0.5],
            [0.2, 0.5, 6, 12, 0.5, 16, 8, 0.3],
            [0.8, 0.9, 8, 16, 0.3, 20, 12, 0.4],
        ],
        np.float32,
    )

    def __init__(self) -> None:
        self.pick, self.resets, self.calls = 0, 0, []

    def reset(self) -> None:
        self.resets += 1

    def step(self, costmap, velocity, cmd_vel=None):
        self.calls.append((np.array(costmap), velocity, cmd_vel))
        i = self.pick
        params = dict(zip(PARAM_NAMES, self.table[i].tolist(), strict=True))
        return SimpleNamespace(index=i, name=self.names[i], params=params, q_values=(0.0,) * 3)


def _costmap(size: int = 4, resolution: float = 0.05, frame: str = "odom", value: int = 0):
    return Costmap(np.full(size * size, value, np.int8), size, size, resolution, frame, 1.0)


def _loop(tuner: FakeTuner, **kw) -> TunerLoop:
    geometry = kw.pop("geometry", Geometry(4, 0.05, "odom"))
    return TunerLoop(tuner, geometry, fallback_index(tuner.names, tuner.table), **kw)


def test_occupancy_grid_data_becomes_the_tuners_rows_bottom_up_with_unknown_kept():
    # OccupancyGrid.data is row-major from the origin cell (x fastest, then y): width 3, height 2
    data = np.array([0, -1, 100, 5, 6, 7], np.int8)
    want = np.array(
        [[0, -1, 100], [5, 6, 7]], np.int16
    )  # row 0: y = 0 (bottom), as the tuner reads
    for given in (data, tuple(data.tolist())):  # numpy_msg's int8 array, or genpy's tuple
        grid = grid_from_occupancy(given, 3, 2)
        assert grid.dtype == np.int16 and np.array_equal(grid, want)
    with pytest.raises(ValueError, match=r"holds 6 values, info says 2 x 2"):
        grid_from_occupancy(data, 2, 2)


def test_geometry_mismatch_falls_back_unless_resampled():
    tuner = FakeTuner()
    loop = _loop(tuner)
    now, fresh = 10.0, 9.9
    assert loop.tick(now, _costmap(), fresh, (0.1, 0.0), fresh).reason == "tuner"
    assert loop.tick(now, _costmap(resolution=0.0502), fresh, (0.1, 0.0), fresh).reason == "tuner"
    for bad, words in (
        (_costmap(resolution=0.1), "4 x 4 cells at 0.1 m"),
        (_costmap(size=6), "6 x 6 cells at 0.05 m"),
        (_costmap(frame="map"), "frame 'map'"),
    ):
        tick = loop.tick(now, bad, fresh, (0.1, 0.0), fresh)
        assert tick.reason == "fallback:geometry" and words in tick.detail, tick.detail
        assert tick.name == "slow" and tick.q_values is None  # the lowest max_vel_x
    assert len(tuner.calls) == 2
    # the warning comes once per change of reason, not every tick
    loop = _loop(FakeTuner())
    logs = [loop.tick(now, _costmap(size=6), fresh, (0, 0), fresh).log for _ in range(3)]
    assert logs[0][0] == "warn" and "trained on 4 x 4 cells at 0.05 m in frame 'odom'" in logs[0][1]
    assert logs[1:] == [None, None]
    # resample: a finer, larger window around the centre is max-pooled; the frame still counts
    tuner = FakeTuner()
    loop = _loop(tuner, resample=True)
    data = np.zeros((8, 8), np.int8)
    data[3, 4] = 90  # source rows 2-3, columns 4-5 make the training cell (1, 2)
    fine = Costmap(data.ravel(), 8, 8, 0.025, "odom", 1.0)
    tick = loop.tick(now, fine, fresh, (0, 0), fresh)
    assert tick.reason == "tuner" and tick.detail.startswith("resampled") and tick.log[0] == "info"
    got = tuner.calls[-1][0]
    assert got.shape == (4, 4) and got[1, 2] == 90 and got.sum() == 90
    assert loop.tick(now, _costmap(frame="map"), fresh, (0, 0), fresh).reason == "fallback:geometry"


def test_resample_grid_keeps_obstacles_and_centres_the_window():
    rng = np.random.default_rng(0)
    grid = rng.integers(-1, 101, (6, 6)).astype(np.int16)
    same = resample_grid(grid, 0.05, Geometry(6, 0.05))
    assert np.array_equal(same, grid)  # the training geometry is left as it is
    fine = resample_grid(grid, 0.05, Geometry(3, 0.1))  # 2 x 2 source cells per cell: max-pool
    assert np.array_equal(fine, grid.reshape(3, 2, 3, 2).max(axis=(1, 3)))
    coarse = resample_grid(grid, 0.1, Geometry(12, 0.05))  # nearest: each source cell twice
    assert np.array_equal(coarse, grid.repeat(2, 0).repeat(2, 1))
    big = resample_grid(grid, 0.05, Geometry(8, 0.05))  # beyond the source: unknown
    assert np.array_equal(big[1:7, 1:7], grid) and (big[0] == -1).all() and (big[:, 7] == -1).all()


def test_stale_input_falls_back_and_the_tuner_starts_a_new_route_when_it_returns():
    tuner = FakeTuner()
    loop = _loop(tuner, stale_after=0.5, costmap_topic="/cm", odom_topic="/odom")
    tick = loop.tick(0.0, None, None, None, None)
    assert (tick.reason, tick.name) == ("fallback:stale", "slow")
    assert "no cost-map received yet on /cm" in tick.detail and tick.log[0] == "warn"
    cm = _costmap()
    tick = loop.tick(1.0, cm, 0.9, (0.2, 0.1), 0.95)
    assert tick.reason == "tuner" and tick.reset and tuner.resets == 1
    assert tuner.calls[-1][2] is None and tick.log[0] == "info"  # a route's first step
    tick = loop.tick(1.1, cm, 1.05, (0.2, 0.1), 1.05, cmd_vel=(0.3, -0.1))
    assert not tick.reset and tick.cmd_vel_source == "twist" and tuner.calls[-1][2] == (0.3, -0.1)
    tick = loop.tick(1.2, cm, 1.15, (0.2, 0.1), 1.15)  # no twist since the last tick
    assert tick.cmd_vel_source == "odometry" and tuner.calls[-1][2] == (0.2, 0.1)
    tick = loop.tick(2.0, cm, 1.15, (0.2, 0.1), 1.95)  # the cost-map stopped
    assert tick.reason == "fallback:stale" and "cost-map on /cm is 0.85 s old" in tick.detail
    tick = loop.tick(2.1, cm, 2.05, (0.2, 0.1), 1.15)  # then the odometry
    assert tick.reason == "fallback:stale" and "odometry on /odom" in tick.detail
    assert tick.log is None  # one warning per change of reason
    tick = loop.tick(2.2, cm, 2.15, (0.2, 0.1), 2.15, cmd_vel=(0.1, 0.0))
    assert tick.reason == "tuner" and tick.reset and tuner.resets == 2  # new memory
    assert tuner.calls[-1][2] is None and tick.cmd_vel_source is None
    assert len(tuner.calls) == 4

    def refuse(*args):
        raise ValueError("costmap values must be OccupancyGrid's -1 (unknown) or 0-100")

    tuner.step = refuse
    tick = loop.tick(2.3, cm, 2.25, (0.2, 0.1), 2.25)
    assert tick.reason == "fallback:error" and "refused the input: costmap values" in tick.detail


def test_reconfigure_only_when_the_set_changes_and_retry_a_failed_one():
    tuner = FakeTuner()
    loop = _loop(tuner)
    cm, now = _costmap(), 1.0

    def tick():
        return loop.tick(now, cm, now, (0.0, 0.0), now)

    first = tick()
    assert first.apply == ("dwa", "inflation")  # once at start
    for target in first.apply:
        loop.mark_applied(target, first.index)
    assert tick().apply == ()  # the same set: nothing to send
    tuner.pick = 2
    changed = tick()
    assert changed.apply == ("dwa", "inflation") and changed.name == "mid"
    loop.mark_applied("dwa", changed.index)  # the inflation layer's update failed: retried
    assert tick().apply == ("inflation",)
    loop.mark_applied("inflation", 2)
    assert tick().apply == ()
    stale = loop.tick(now + 5, cm, now, (0.0, 0.0), now)
    assert stale.apply == ("dwa", "inflation") and stale.params["max_vel_x"] == pytest.approx(0.2)


def test_reconfigure_values_names_and_the_fallback_set():
    params = dict(zip(PARAM_NAMES, FakeTuner.table[0].tolist(), strict=True))
    dwa = ros_config(params, DWA_NAMES)
    assert set(dwa) == {
        "max_vel_x",
        "max_vel_theta",
        "vx_samples",
        "vth_samples",
        "occdist_scale",
        "path_distance_bias",
        "goal_distance_bias",
    }
    assert type(dwa["vx_samples"]) is int and type(dwa["vth_samples"]) is int
    assert dwa["vth_samples"] == 20 and type(dwa["max_vel_x"]) is float
    assert dwa["occdist_scale"] == 0.1  # the shortest float, not float32's 0.10000000149...
    assert ros_config(params, INFLATION_NAMES) == {"inflation_radius": 0.5}
    names = name_map({"max_vel_theta": "max_rot_vel", "occdist_scale": ""}, DWA_NAMES)
    assert names["max_vel_theta"] == "max_rot_vel" and "occdist_scale" not in names
    assert names["vtheta_samples"] == "vth_samples"
    with pytest.raises(ValueError, match=r"\['max_speed'\] are not the tuner's"):
        name_map({"max_speed": "max_vel_x"}, DWA_NAMES)
    assert fallback_index(FakeTuner.names, FakeTuner.table) == 1  # the lowest max_vel_x
    assert fallback_index(FakeTuner.names, torch.tensor(FakeTuner.table), "mid") == 2
    with pytest.raises(ValueError, match=r"'nope' is not a set of the checkpoint.*'fast'"):
        fallback_index(FakeTuner.names, FakeTuner.table, "nope")


def test_the_package_imports_no_ros_and_says_what_to_install_without_it(monkeypatch, tmp_path):
    if importlib.util.find_spec("rospy") is not None:
        pytest.skip("rospy is importable here without the system's packages")
    assert "rospy" not in sys.modules  # ptdrl.ros and ptdrl.ros.logic are imported above
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.setattr(ptdrl_ros, "ROS_DIST_PACKAGES", str(tmp_path))
    with pytest.raises(ImportError, match=r"apt-get install ros-core python3-rospy"):
        ptdrl_ros.import_ros()
    assert sys.path[-1] == str(tmp_path)  # appended at the end, only when rospy was missing


def test_launch_file_and_readme_name_the_nodes_parameters():
    launch_params = set(re.findall(r'<param name="(\w+)"', LAUNCH.read_text()))
    assert launch_params <= set(PARAMS) and {"run", "rate", "fallback_set"} <= launch_params
    readme = (REPO / "README.md").read_text()
    missing = [k for k in PARAMS if f"| `~{k}` |" not in readme]
    assert not missing, f"README's ROS parameter table lacks {missing}"


@pytest.mark.slow
def test_roslaunch_finds_the_node_and_sets_its_parameters(tmp_path):
    if shutil.which("roslaunch") is None:
        pytest.skip("roslaunch not installed: the launch file is not resolved")
    env = {**os.environ, "ROS_HOME": str(tmp_path), "ROS_PACKAGE_PATH": str(LAUNCH.parents[1])}

    def roslaunch(*args: str) -> str:
        out = subprocess.run(["roslaunch", *args], env=env, capture_output=True, text=True)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout

    args = roslaunch("--args", "/ptdrl_tuner", str(LAUNCH), "run:=/r", "python:=/venv/python")
    assert 'PTDRL_PYTHON="/venv/python"' in args and "ptdrl/ros/scripts/ptdrl_tuner" in args
    dumped = yaml.safe_load(roslaunch("--dump-params", str(LAUNCH), "run:=/r", "fallback_set:=3"))
    assert dumped["/ptdrl_tuner/run"] == "/r" and dumped["/ptdrl_tuner/fallback_set"] == "3"
    assert dumped["/ptdrl_tuner/rate"] == 10.0 and dumped["/ptdrl_tuner/resample"] is False


# --- the node against a real roscore ----------------------------------------------------------
# Both tests wait mostly on subprocesses (roscore, the stand-in, the node importing torch, the
# player): they run as background runs (tests/conftest.py), on the second core; their tuner,
# episode and offline choices are built by this file as a script (``build``), in a subprocess
# too: torch in the background thread would hold the GIL and draw from the foreground tests'
# global RNG.


def _train(tmp: Path) -> SimpleNamespace:
    """Random VAE / MDN-RNN checkpoints and a short DDQN run on them (as in
    tests/test_tuner_inference.py)."""
    torch.manual_seed(0)
    save_vae(ConvVAE(latent_dim=8), tmp / "vae.pt")
    save_mdnrnn(MDNRNN(latent_dim=8, action_dim=3, hidden=16, gaussians=2), tmp / "mdnrnn.pt")
    cfg = compose_config(
        "ddqn",
        [
            *SMALL_HOUSE,
            "crowd.num_humans=3",
            "env.compile=false",
            "params=ptdrl4",
            "inputs.vae=x",
            "inputs.mdnrnn=x",
        ],
    )
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    wm = load_world_model(tmp / "vae.pt", tmp / "mdnrnn.pt")
    section = {k: v for k, v in cfg["ddqn"].items() if k not in STAGE_KEYS}
    algo = dataclasses.replace(
        DDQNConfig.from_mapping(section),
        total_frames=160,
        learning_starts=40,
        batch_size=16,
        compile=False,
        qnet_hidden=(16, 16),
        checkpoint_every=10**9,
    )
    DDQNTrainer(
        lambda seed: make_tuner_env(cfg, wm, 4, seed, occ, fields),
        algo,
        tmp / "ddqn",
        progress=False,
        logger="",
        tuner=tuner_record(cfg, "zhv", False),
    ).train()
    return SimpleNamespace(tmp=tmp, cfg=cfg, occ=occ, fields=fields, wm=wm)


EPISODE_STEPS = 30


def _record_episode(run: SimpleNamespace) -> SimpleNamespace:
    """A simulator episode driven by the greedy policy, as a robot would publish it: the
    cost-map window (OccupancyGrid values, free cells of its first row as unknown, -1), the
    velocity and the twist sent after each step; saved for the player. And the tuner the node
    runs (``folder``: a run folder of links, ``ddqn``): the short run's Q-network prefers one
    set all along, so its last bias is shifted by the episode's mean Q-values: the sets nearly
    tie and the choice changes along the episode."""
    cfg, s = run.cfg, run.cfg["costmap"]["size_cells"]
    lo = (cfg["env"]["episode"]["observation_size"] - s) // 2
    env = make_tuner_env(cfg, run.wm, 1, 77, run.occ, run.fields)
    actor = load_q_actor(run.tmp / "ddqn" / CHECKPOINT)
    grids, velocity, cmd_vel = [], [], []
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for _ in range(EPISODE_STEPS):
            td = actor(td)
            grids.append(td["costmap"][0, 0, lo : lo + s, lo : lo + s].numpy().astype(np.int16))
            velocity.append(td["velocity"][0].numpy())
            td = env.step(td)
            cmd_vel.append(td["next"]["cmd_vel"][0].numpy())
            if bool(td["next"]["done"][0]):
                break
            td = env.step_mdp(td)
    grids = np.stack(grids)
    first_row = grids[:, 0]
    first_row[first_row == 0] = -1  # unknown: the tuner reads it as free, as the simulator's 0
    ep = SimpleNamespace(
        grids=grids,
        velocity=np.stack(velocity).astype(np.float32),
        cmd_vel=np.stack(cmd_vel).astype(np.float32),
        resolution=float(cfg["costmap"]["resolution"]),
        frame="odom",
    )
    path = run.tmp / "episode.npz"
    assert len(grids) >= 10 and (grids == -1).any() and (grids > 0).any()
    np.savez(path, **vars(ep))
    trained = run.tmp / "ddqn" / CHECKPOINT
    tuner = Tuner.load(vae=run.tmp / "vae.pt", mdnrnn=run.tmp / "mdnrnn.pt", ddqn=trained)
    mean_q = torch.tensor([c.q_values for c in _offline(tuner, ep, range(len(grids)))]).mean(0)
    ckpt = torch.load(trained, weights_only=False)
    last_bias = [k for k in ckpt["actor"] if k.endswith(".bias")][-1]
    ckpt["actor"][last_bias] = ckpt["actor"][last_bias] - mean_q
    (run.tmp / "tied").mkdir()
    torch.save(ckpt, run.tmp / "tied" / CHECKPOINT)
    folder = run.tmp / "run"
    for stage, name in (("vae", "vae.pt"), ("mdnrnn", "mdnrnn.pt")):
        (folder / stage).mkdir(parents=True)
        (folder / stage / name).symlink_to(run.tmp / name)
    (folder / "ddqn").symlink_to(run.tmp / "tied")
    return SimpleNamespace(**vars(ep), path=path, folder=folder, ddqn=run.tmp / "tied" / CHECKPOINT)


def _offline(tuner: Tuner, ep, steps: range) -> list:
    """The offline Tuner's choices on the episode's steps, from a new route."""
    tuner.reset()
    return [
        tuner.step(ep.grids[t], ep.velocity[t], ep.cmd_vel[t - 1] if t != steps[0] else None)
        for t in steps
    ]


def _choice(c) -> dict:
    return {"index": c.index, "name": c.name, "q_values": list(c.q_values)}


def _build(tmp: Path) -> None:
    """What the node tests need, in ``tmp`` (this file's ``build``): the trained run, the
    recorded episode (``episode.npz``) and the tuner's run folder (``run``, its tied DDQN in
    ``tied``), and in ``offline.json`` the offline Tuner of that folder: its sets (names,
    table), its choices along the episode from a new route (``steps``) and its choice on the
    first step of a new route after them (``again``)."""
    ep = _record_episode(_train(tmp))
    tuner = Tuner.load(ep.folder)
    steps = _offline(tuner, ep, range(len(ep.grids)))
    tuner.reset()
    again = tuner.step(ep.grids[0], ep.velocity[0])
    offline = {
        "names": list(tuner.names),
        "table": tuner.table.tolist(),
        "steps": [_choice(c) for c in steps],
        "again": _choice(again),
    }
    (tmp / "offline.json").write_text(json.dumps(offline))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(cmd: list[str], log: Path, env: dict | None = None) -> subprocess.Popen:
    """A subprocess in a process group of its own (stopped whole), output to ``log``."""
    with open(log, "w") as out:
        return subprocess.Popen(
            cmd, cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )


def _stop(proc: subprocess.Popen) -> None:
    """SIGINT to the process group (ROS shuts down cleanly), then SIGKILL."""
    for sig, wait in ((signal.SIGINT, 20), (signal.SIGKILL, 20)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(wait)
            break
        except subprocess.TimeoutExpired:
            continue
    try:  # what the group left behind (roscore's master and rosout)
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _logs(logs) -> str:
    return "\n".join(f"--- {log}\n{Path(log).read_text()[-3000:]}" for log in logs)


def _wait(what: str, done, procs=(), logs=(), timeout: float = WAIT_S) -> None:
    """Until ``done()``; fails with the ``logs`` when one of ``procs`` exits or on timeout."""
    deadline = time.monotonic() + timeout
    while not done():
        dead = [p for p in procs if p.poll() is not None]
        if dead or time.monotonic() > deadline:
            pytest.fail(f"{what}: {'a process exited' if dead else 'timed out'}\n{_logs(logs)}")
        time.sleep(0.05)


def _ros_missing() -> str:
    if shutil.which("roscore") is None:
        return "roscore is not installed (apt-get install ros-core)"
    probe = [sys.executable, "-c", "from ptdrl.ros import import_ros; import_ros()"]
    out = subprocess.run(probe, capture_output=True, text=True)
    return out.stderr.strip().splitlines()[-1] if out.returncode else ""


_BUILT: list[Path] = []  # the first node run's build, for the next (one background lane)


def _start_build(tmp: Path) -> tuple[Path, subprocess.Popen | None]:
    """This file's ``build`` into ``tmp / "build"``, started (None: a former run's, reused)."""
    if _BUILT:
        return _BUILT[0], None
    built = tmp / "build"
    built.mkdir()
    cmd = [sys.executable, str(Path(__file__).resolve()), "build", str(built)]
    return built, _start(cmd, tmp / "build.log")


def _node_run(tmp: Path, mode: str, node_args) -> dict:
    """A roscore on a free port (its ROS_HOME and logs in ``tmp``), the stand-in move_base, the
    node with ``node_args(build folder)`` and the player in ``mode``: the player's records
    (``records``), the stand-in's calls (``calls``), the offline Tuner (``offline``, see
    :func:`_build`) and the episode's velocity and twists. ``{"skip": why}`` without ROS."""
    why = _ros_missing()
    if why:
        return {"skip": f"ROS 1 is not available: {why}"}
    port = _free_port()
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": str(tmp / "home"),
        "ROS_LOG_DIR": str(tmp / "log"),
        "PYTHONUNBUFFERED": "1",
    }
    env.pop("ROS_HOSTNAME", None)
    calls, procs = tmp / "calls.jsonl", []

    def listening() -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0

    def serving() -> bool:
        return calls.exists() and "ready" in calls.read_text()

    try:
        procs.append(core := _start(["roscore", "-p", str(port)], tmp / "roscore.log", env))
        built, build = _start_build(tmp)  # builds while roscore starts
        if build is not None:
            procs.append(build)
        _wait("roscore", listening, (core,), (tmp / "roscore.log",))
        cmd = [sys.executable, str(HERE / "ros_standin.py"), str(calls)]
        procs.append(standin := _start(cmd, tmp / "standin.log", env))
        _wait("stand-in", serving, (standin,), (tmp / "standin.log",))
        if build is not None:
            log = tmp / "build.log"
            _wait("build", lambda: build.poll() is not None, logs=(log,), timeout=5 * WAIT_S)
            assert build.returncode == 0, _logs([log])
            _BUILT.append(built)
        records = _play(env, tmp, built / "episode.npz", mode, node_args(built))
    finally:
        for proc in reversed(procs):
            _stop(proc)
    ep = np.load(built / "episode.npz")
    return {
        "records": records,
        "calls": [json.loads(line) for line in calls.read_text().splitlines()],
        "offline": json.loads((built / "offline.json").read_text()),
        "velocity": ep["velocity"].tolist(),
        "cmd_vel": ep["cmd_vel"].tolist(),
    }


def _play(env: dict, tmp: Path, episode: Path, mode: str, node_args: list[str]) -> list[dict]:
    """Start the node (named ``/tuner_<mode>``), play ``episode`` to it (ros_player.py
    ``mode``), stop it: the player's records. Fails early, with the logs, when the node exits."""
    node_log, player_log = tmp / "node.log", tmp / "player.log"
    out, name = tmp / "player.jsonl", f"tuner_{mode}"
    cmd = [sys.executable, "-m", "ptdrl.ros.node", f"__name:={name}", *node_args]
    node = _start(cmd, node_log, env)
    player = None
    try:
        cmd = [
            sys.executable,
            str(HERE / "ros_player.py"),
            str(episode),
            str(out),
            mode,
            f"/{name}",
        ]
        player = _start(cmd, player_log, env)
        _wait(
            f"player ({mode})",
            lambda: player.poll() is not None,
            (node,),
            (node_log, player_log),
            timeout=5 * WAIT_S,  # the player's own waits are WAIT_S each
        )
        assert player.returncode == 0, _logs([node_log, player_log])
    finally:
        for proc in (player, node):
            if proc is not None:
                _stop(proc)
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert records[-1]["kind"] == "done", records[-3:]
    return records


def _ros_lockstep(tmp: Path) -> dict:
    """The node with ``~trigger: costmap`` on the lockstep player (see :func:`_node_run`)."""
    return _node_run(
        tmp,
        "lockstep",
        lambda built: [
            f"_run:={built / 'run'}",
            "_trigger:=costmap",
            "_sync_timeout:=60",  # wait for each step's odometry and twist
            "_stale_after:=600",  # never stale while replaying, however slow the machine
            "_costmap_frame:=odom",
        ],
    )


def _ros_timer(tmp: Path) -> dict:
    """The node on its timer (checkpoints by path) on the timed player (see :func:`_node_run`)."""
    return _node_run(
        tmp,
        "timed",
        lambda built: [
            f"_vae:={built / 'vae.pt'}",
            f"_mdnrnn:={built / 'mdnrnn.pt'}",
            f"_ddqn:={built / 'tied' / CHECKPOINT}",
            "_stale_after:=1.0",
            "_fallback_set:=1",  # a name (YAML reads it as a number)
        ],
    )


def _expected_call(table: torch.Tensor, index: int, server: str) -> dict:
    """The stand-in's record of a reconfigure to set ``index`` (DWAPlannerROS's Noetic names,
    written out here; integers among the ints)."""
    v = table[index].tolist()
    if server == "dwa":
        doubles = {
            "max_vel_x": v[0],
            "max_vel_theta": v[1],
            "occdist_scale": v[4],
            "path_distance_bias": v[5],
            "goal_distance_bias": v[6],
        }
        ints = {"vx_samples": int(v[2]), "vth_samples": int(v[3])}
    else:
        doubles, ints = {"inflation_radius": v[7]}, {}
    return {"ints": ints, "doubles": doubles, "bools": {}, "strs": {}}


def _calls(records: list[dict], server: str) -> list[dict]:
    path = {
        "dwa": "/move_base/DWAPlannerROS",
        "inflation": "/move_base/local_costmap/inflation_layer",
    }
    return [r for r in records if r.get("server") == path[server]]


def _same_calls(got: list[dict], table: torch.Tensor, indices: list[int], server: str) -> bool:
    want = [_expected_call(table, i, server) for i in indices]
    return len(got) == len(want) and all(
        g["ints"] == w["ints"]
        and all(type(x) is int for x in g["ints"].values())
        and g["doubles"] == pytest.approx(w["doubles"], rel=1e-6)
        and (g["bools"], g["strs"]) == ({}, {})
        for g, w in zip(got, want, strict=True)
    )


def _dedup(indices: list[int]) -> list[int]:
    return [i for k, i in enumerate(indices) if k == 0 or i != indices[k - 1]]


@pytest.mark.slow
@pytest.mark.background(run=_ros_lockstep)
def test_node_replays_the_offline_tuner_step_by_step(background):
    """``~trigger: costmap``: one tick per cost-map; the player waits for each reply."""
    if "skip" in background:
        pytest.skip(background["skip"])
    records, offline = background["records"], background["offline"]
    replies = {
        r["data"]["costmap_stamp"]: r["data"]
        for r in records
        if r["kind"] == "context" and r["data"]["costmap_stamp"] is not None
    }
    table = torch.tensor(offline["table"], dtype=torch.float32)  # Tuner.table
    want = offline["steps"]  # the offline Tuner's choices on the episode's steps
    steps = range(len(want))
    assert len({c["index"] for c in want}) > 1  # changes of set to reconfigure
    for t, choice in zip(steps, want, strict=True):
        got = replies[1000.0 + t]
        assert (got["reason"], got["reset"]) == ("tuner", t == 0), got
        assert (got["index"], got["set"]) == (choice["index"], choice["name"]), f"step {t}"
        torch.testing.assert_close(
            torch.tensor(got["q_values"]), torch.tensor(choice["q_values"]), atol=1e-5, rtol=1e-5
        )
        assert got["velocity"] == background["velocity"][t]
        if t:
            assert (
                got["cmd_vel_source"] == "twist" and got["cmd_vel"] == background["cmd_vel"][t - 1]
            )
    fallback = int(np.argmin(table[:, 0].numpy()))  # the lowest max_vel_x
    other = replies[2000.0]  # twice the resolution: the fallback set
    assert (other["reason"], other["index"], other["q_values"]) == (
        "fallback:geometry",
        fallback,
        None,
    )
    assert "at 0.1 m in frame 'odom'" in other["detail"], other["detail"]
    back = replies[3000.0]  # the training geometry again: a new route
    again = offline["again"]  # the offline Tuner on the first step, reset
    assert (back["reason"], back["reset"], back["index"]) == ("tuner", True, again["index"])
    torch.testing.assert_close(torch.tensor(back["q_values"]), torch.tensor(again["q_values"]))
    # reconfigured once at start (the watchdog's fallback before the first cost-map, or the first
    # choice) and at every change of set, with DWAPlannerROS's names and types
    ticks = [*(c["index"] for c in want), fallback, again["index"]]
    for server in ("dwa", "inflation"):
        calls = _calls(background["calls"], server)
        assert _same_calls(calls, table, _dedup(ticks), server) or _same_calls(
            calls, table, _dedup([fallback, *ticks]), server
        ), (server, calls, ticks)
    for a, b in pairwise([replies[1000.0 + t] for t in steps] + [other, back]):
        assert (b["reconfigured"] == ["dwa", "inflation"]) == (b["index"] != a["index"])


@pytest.mark.slow
@pytest.mark.background(run=_ros_timer)
def test_node_on_its_timer_falls_back_on_stale_input(background):
    """``~trigger: timer`` (the robot's mode) at 10 Hz: choices while the player publishes,
    the fallback set (by name) when it pauses for over ``~stale_after``, the tuner again
    (reset) when it resumes; reconfigured only on a change of set."""
    if "skip" in background:
        pytest.skip(background["skip"])
    records, offline = background["records"], background["offline"]
    table = torch.tensor(offline["table"], dtype=torch.float32)  # Tuner.table
    names = tuple(offline["names"])
    fallback = names.index("1")
    marks = {r["name"]: r["t"] for r in records if r["kind"] == "mark"}
    contexts = [(r["t"], r["data"]) for r in records if r["kind"] == "context"]
    chosen = [d for t, d in contexts if d["reason"] == "tuner"]
    assert any(t < marks["pause"] for t, d in contexts if d["reason"] == "tuner")
    for d in chosen:  # the tuner's own choice: the greedy set of its Q-values
        assert len(d["q_values"]) == len(names) and d["index"] == int(np.argmax(d["q_values"]))
        assert d["set"] == names[d["index"]]
        assert d["cmd_vel_source"] in (("twist", "odometry") if not d["reset"] else (None,))
    stale = next(d for t, d in contexts if t > marks["pause"] and d["reason"] == "fallback:stale")
    assert (stale["set"], stale["index"], stale["q_values"]) == ("1", fallback, None)
    assert "s old" in stale["detail"], stale["detail"]
    assert any(t > marks["resume"] and d["reason"] == "tuner" and d["reset"] for t, d in contexts)
    # only on change: a tick reconfigures exactly when its set differs from the last tick's
    for (_, a), (_, b) in pairwise(contexts):
        assert (b["reconfigured"] == ["dwa", "inflation"]) == (b["index"] != a["index"]), (a, b)
    calls = _calls(background["calls"], "dwa")
    changes = [d["index"] for _, d in contexts if d["reconfigured"]]  # the stale tick's included
    assert any(
        _same_calls(calls[k : k + len(changes)], table, changes, "dwa")
        for k in range(len(calls) - len(changes) + 1)
    ), (calls, changes)


if __name__ == "__main__":  # the node tests' build, in a subprocess of their background runs
    if sys.argv[1:2] != ["build"] or len(sys.argv) != 3:
        raise SystemExit("usage: test_ros_node.py build <folder>")
    _build(Path(sys.argv[2]))
