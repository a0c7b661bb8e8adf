"""Shared fixtures: the project's default configs (composed from conf/ with Hydra), maps and a tiny
real collection."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

# One numba thread, set before numba is imported: else the first call of the DWA's CPU
# wavefront (numba's OpenMP layer) sets the process's OpenMP threads, torch's intra-op threads
# included, to the core count, whatever torch.set_num_threads said, here and in the stages that
# tests start as subprocesses (they inherit this). On a busy 2-core machine a second thread
# mostly waits, at several times the CPU time.
os.environ["NUMBA_NUM_THREADS"] = "1"

from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import torch

from ptdrl.config import compose_config as compose_project_config
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap

__all__ = ["SMALL_HOUSE", "compose_config"]

# The simulator's tensors are small: one intra-op thread avoids waiting on a busy second core.
torch.set_num_threads(1)


def compose_config(name: str = "nav", overrides: list[str] | None = None) -> dict:
    """The project's config, with the simulator eager (``env.compile=false``) unless the test
    asks otherwise: compiling costs seconds per batch shape, and the compiled motion is checked
    against the eager one in test_crowd / test_world."""
    overrides = list(overrides or [])
    cfg = compose_project_config(name, overrides)
    if "compile" in cfg.get("env", {}) and not any(o.startswith("env.compile=") for o in overrides):
        cfg = compose_project_config(name, [*overrides, "env.compile=false"])
    return cfg


REPO = Path(__file__).resolve().parents[1]
SHARED_MAPS = REPO.parent / "shared" / "maps"
# Overrides for a run on the AWS small house with 8 goal places: its goal fields are planned in
# ~0.1 s (the procedural hospital's 50 take ~4 s), for tests that need some map, not that one.
SMALL_HOUSE = [
    "map=aws_small_house",
    f"map.path={SHARED_MAPS / 'aws_small_house' / 'map.yaml'}",
    "map.num_goals=8",
]


def pytest_sessionstart(session) -> None:
    """One clear error instead of ~30 tests failing with "map YAML file not found": the suite
    reads the project's shared folder (maps, BARN worlds) beside the checkout."""
    if not SHARED_MAPS.is_dir():
        raise pytest.UsageError(
            f"the tests read {SHARED_MAPS.parent} (the project's shared maps and BARN worlds), "
            "which does not exist: run them from a checkout whose parent folder holds shared/"
        )


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests that check a background run go last (in their order): the in-process tests
    then run while the background lane works, instead of waiting for a run at the first test
    that checks it (~80 s of waits in a 320-s suite on a quiet 2-core machine)."""
    items.sort(key=lambda item: item.get_closest_marker("background") is not None)


def experiment_command(script: str, *overrides: str) -> list[str]:
    """The command line of ``experiments/<script>`` with Hydra ``overrides``."""
    return [sys.executable, str(REPO / "experiments" / script), *overrides]


def run_test_script(test_file: str, *args: str, cwd: Path) -> dict:
    """Run a test module as a script (its ``if __name__ == "__main__"`` part, for the background
    lane) in a subprocess: the JSON object its last line of stdout prints."""
    cmd = [sys.executable, str(Path(test_file).resolve()), *args]
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_experiment(script: str, *overrides: str) -> str:
    """Run ``experiments/<script>`` to its end (it must succeed): its stdout."""
    out = subprocess.run(
        experiment_command(script, *overrides), cwd=REPO, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-4000:]
    return out.stdout


@pytest.fixture(scope="session", autouse=True)
def _background_runs(request, tmp_path_factory) -> dict[str, Future]:
    """The subprocess runs of the selected tests marked ``@pytest.mark.background(run=f)``, all
    started when the session starts, one after the other in the tests' order, on a thread of
    their own: ``f(tmp_dir)`` starts the subprocesses and returns what the test checks. The
    suite's torch runs on one thread, so these use the machine's second core while pytest runs
    the in-process tests on the first: on 2 cores the two lanes (about equally long, ~5 min
    each on a busy 2-core machine) overlap. Tests that name the same ``f`` share its one run.
    ``--durations`` shows a test's wait for its run as its setup."""
    lane = ThreadPoolExecutor(max_workers=1, thread_name_prefix="background")
    runs, started = {}, {}  # tests that name the same run share one (started once)
    for item in request.session.items:
        marker = item.get_closest_marker("background")
        if marker is not None:
            run = marker.kwargs["run"]
            if run not in started:
                tmp = tmp_path_factory.mktemp(run.__name__.strip("_"))
                started[run] = lane.submit(_timed, run, tmp)
            runs[item.nodeid] = started[run]
    yield runs
    lane.shutdown(wait=True, cancel_futures=True)  # after a -x stop: the one running finishes


# (name, start, end) of each background run, seconds since the lane started: the suite's summary
# prints them, to show how the two lanes' lengths compare (the suite's budget).
LANE: list[tuple[str, float, float]] = []
_LANE_T0 = time.perf_counter()


def _timed(run, tmp: Path):
    start = time.perf_counter() - _LANE_T0
    try:
        return run(tmp)
    finally:
        LANE.append((run.__name__.strip("_"), start, time.perf_counter() - _LANE_T0))


def pytest_terminal_summary(terminalreporter) -> None:
    """The background lane's runs: when each started and ended (wall-clock, not a test)."""
    if LANE:
        runs = ", ".join(f"{name} {a:.0f}-{b:.0f} s" for name, a, b in LANE)
        terminalreporter.write_line(f"background lane (s since the session started): {runs}")


@pytest.fixture
def background(request, _background_runs):
    """What the test's ``background`` run returned: waits for it (no deadline: a slow machine
    makes the test slow, never failing); an assertion that failed in the run fails the test."""
    return _background_runs[request.node.nodeid].result()


@pytest.fixture(scope="session")
def world_cfg() -> dict:
    return compose_config("world")


@pytest.fixture(scope="session")
def hospital() -> tuple[OccupancyMap, GoalFields]:
    """The default map (the procedural hospital of ``conf/map/hospital.yaml``) and its goal
    fields as the stages plan them, ``plan_fields(map, map config, robot radius)``: planned once
    (~4 s) for every test module that drives in it (read-only: no test changes them)."""
    cfg = compose_config("nav")
    occ = load_map(cfg["map"])
    return occ, plan_fields(occ, cfg["map"], cfg["robot"]["radius"])


# The tiny real collection of collected_dataset: 16 envs x 10 control steps in the small house
# (cheap to plan) with 4 humans, episodes cut at 10 steps: 16 episodes, 160 rows.
COLLECTED = {"envs": 16, "steps": 10, "max_steps": 10}


@pytest.fixture(scope="session")
def collected_dataset(tmp_path_factory) -> Path:
    """A world-model dataset written by the real collector
    (:func:`ptdrl.collectors.dataset.collect_dataset`, random parameter switching), as the
    collect stage writes it (see ``COLLECTED``); tests read it, never write to it."""
    from ptdrl.collectors.dataset import collect_dataset
    from ptdrl.envs.factory import make_nav_env
    from ptdrl.policies.random_switch import RandomSwitchPolicy

    cfg = compose_config(
        "nav",
        [
            *SMALL_HOUSE,
            "crowd.num_humans=4",
            f"env.episode.max_steps={COLLECTED['max_steps']}",
        ],
    )
    b = COLLECTED["envs"]
    path = tmp_path_factory.mktemp("collected") / "dataset"
    threads = torch.get_num_threads()
    collect_dataset(
        lambda seed: make_nav_env(cfg, batch_size=b, seed=seed),
        lambda env, seed: RandomSwitchPolicy(len(env.param_sets), b, seed=seed),
        path,
        total_frames=b * COLLECTED["steps"],
        frames_per_batch=b * COLLECTED["steps"],
        progress=False,
    )
    # The DWA's CPU wavefront (numba, OpenMP threading layer) leaves torch with 2 intra-op
    # threads: on a busy machine the tests that train after it would run several times slower.
    torch.set_num_threads(threads)
    return path


def box_map(
    width_m: float, height_m: float, resolution: float = 0.05, places: dict | None = None
) -> tuple[np.ndarray, OccupancyMap]:
    """An empty rectangular room with one-cell outer walls; returns (grid, map)."""
    h, w = round(height_m / resolution), round(width_m / resolution)
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ, OccupancyMap.from_occupancy(occ, resolution, (0.0, 0.0), "box", places)


def corridor_map(
    width: float = 2.0, length: float = 14.0, resolution: float = 0.05
) -> OccupancyMap:
    """A straight corridor along x with 2-cell walls and places 'west' and 'east' at its ends."""
    h, w = round((width + 0.2) / resolution), round(length / resolution)
    occ = np.zeros((h, w), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    mid = (h * resolution) / 2
    places = {"west": (0.8, mid), "east": (length - 0.8, mid)}
    return OccupancyMap.from_occupancy(occ, resolution, (0.0, 0.0), "corridor", places)


def assert_rejects_checkpoint_config(load, good: Path, tmp_path: Path, key: str, value) -> None:
    """``load`` refuses a copy of ``good`` whose saved ``config[key]`` is ``value`` (weights of
    another shape), naming the file and ``'state_dict'``."""
    wrong = tmp_path / "wrong.pt"
    ckpt = torch.load(good, weights_only=True)
    ckpt["config"][key] = value
    torch.save(ckpt, wrong)
    with pytest.raises(ValueError, match=r"wrong\.pt.*'state_dict'"):
        load(wrong)


def assert_unreadable_checkpoints_fail(load, good: Path, tmp_path: Path, keep_bytes: int) -> None:
    """``load`` names the file on a missing, a garbage and a truncated (first ``keep_bytes`` of
    ``good``) checkpoint: FileNotFoundError for the first, ValueError for the others."""
    with pytest.raises(FileNotFoundError, match=r"missing\.pt"):
        load(tmp_path / "missing.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match=r"garbage\.pt"):
        load(garbage)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:keep_bytes])
    with pytest.raises(ValueError, match=r"truncated\.pt"):
        load(truncated)
