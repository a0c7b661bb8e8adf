"""The stage lock with real processes: mutual exclusion, one computation for concurrent jobs, a
SIGKILLed holder taken over; the staleness rules; and a dead holder's lock removed from a
finished stage that the pipeline reuses."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from conftest import compose_config

from ptdrl import pipeline
from ptdrl.pipeline import StageStore, run_pipeline, stage_configs
from ptdrl.stage_lock import LOCK, StageLock

REPO = Path(__file__).resolve().parents[1]

# A job: take the lock, compute the "stage" unless done (logging start and end), release.
JOB = textwrap.dedent(
    """
    import os, sys, time
    from pathlib import Path
    from ptdrl.stage_lock import StageLock
    folder, hold = Path(sys.argv[1]), sys.argv[2]
    log = folder / "log.txt"
    with StageLock(folder, heartbeat_s=0.2, stale_s=60, poll_s=0.05, log=lambda m: None):
        if hold == "forever":
            (folder / "held").write_text(str(os.getpid()))
            time.sleep(3600)
        with log.open("a") as f:
            f.write(f"start {os.getpid()}\\n")
        if not (folder / "done").exists():
            with (folder / "computed").open("a") as f:
                f.write(f"{os.getpid()}\\n")
            time.sleep(float(hold))
            (folder / "done").write_text("1")
        with log.open("a") as f:
            f.write(f"end {os.getpid()}\\n")
    """
)


def start_job(folder: Path, hold: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-c", JOB, str(folder), hold], env=env)


def test_concurrent_jobs_take_turns_and_compute_once(tmp_path):
    jobs = [start_job(tmp_path, "0.3") for _ in range(4)]
    assert [j.wait(timeout=600) for j in jobs] == [0, 0, 0, 0]
    lines = (tmp_path / "log.txt").read_text().split()
    events = list(zip(lines[::2], lines[1::2], strict=True))
    assert len(events) == 8
    for first, second in zip(events[::2], events[1::2], strict=True):
        assert first[0] == "start" and second == ("end", first[1])  # no interleaving
    assert len((tmp_path / "computed").read_text().split()) == 1
    assert not (tmp_path / LOCK).exists()


def test_a_killed_holder_is_taken_over(tmp_path):
    holder = start_job(tmp_path, "forever")
    while not (tmp_path / "held").exists():  # no deadline: waits for the holder to start
        assert holder.poll() is None, "the holder exited early"
        time.sleep(0.05)
    holder.send_signal(signal.SIGKILL)
    holder.wait(timeout=600)
    assert (tmp_path / LOCK).exists()  # the dead holder's lock is still there
    waiter = start_job(tmp_path, "0.0")
    assert waiter.wait(timeout=600) == 0
    assert (tmp_path / "done").exists() and not (tmp_path / LOCK).exists()


def test_staleness_rules(tmp_path):
    lock = StageLock(tmp_path, heartbeat_s=1, stale_s=60)
    here, now = socket.gethostname(), time.time()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    assert lock._is_stale({"host": "elsewhere", "pid": 1, "beat": now - 61})
    assert not lock._is_stale({"host": "elsewhere", "pid": 1, "beat": now})
    assert lock._is_stale({"host": here, "pid": dead.pid, "beat": now})
    assert not lock._is_stale({"host": here, "pid": os.getpid(), "beat": now})
    # a live holder on this host keeps its lock however old its heartbeat (stopped with Ctrl-Z),
    # unless its pid now belongs to a process started at another time (a reused pid)
    start = lock.owner["start"]
    assert not lock._is_stale({"host": here, "pid": os.getpid(), "start": start, "beat": 0.0})
    assert lock._is_stale({"host": here, "pid": os.getpid(), "start": start + 1, "beat": now})
    # a foreign, long-silent lock is taken over at once
    (tmp_path / LOCK).write_text(json.dumps({"host": "elsewhere", "pid": 7, "beat": now - 1000}))
    with StageLock(tmp_path, heartbeat_s=1, stale_s=60, log=lambda m: None) as held:
        assert json.loads((tmp_path / LOCK).read_text())["token"] == held.owner["token"]
    assert not (tmp_path / LOCK).exists()


def test_a_holder_whose_lock_was_taken_over_stops_and_may_not_finish(tmp_path):
    """Another job's record replaces ours (as when it takes over from a holder paused past
    stale_s on another node): our heartbeat stops rewriting the file, check_held raises, and
    releasing leaves the other job's lock in place."""
    held = StageLock(tmp_path, heartbeat_s=0.05, stale_s=60, log=lambda m: None)
    held.acquire()
    held.check_held()  # ours
    other = {"host": "elsewhere", "pid": 7, "token": "theirs", "beat": time.time()}
    (tmp_path / LOCK).write_text(json.dumps(other))
    while held.lost_to is None:  # (the next beat finds out; no deadline: a slow machine waits)
        time.sleep(0.05)
    assert held.lost_to == other
    time.sleep(0.2)  # beats that would have overwritten the other job's record
    assert json.loads((tmp_path / LOCK).read_text()) == other
    with pytest.raises(RuntimeError, match="pid 7 on elsewhere took this job's lock over"):
        held.check_held()
    held.release()
    assert json.loads((tmp_path / LOCK).read_text()) == other


def _lock_record(pid: int, beat: float, host: str | None = None) -> str:
    return json.dumps(
        {"host": host or socket.gethostname(), "pid": pid, "token": "t", "beat": beat}
    )


def test_clear_stale_removes_only_a_gone_holders_lock(tmp_path):
    lock = StageLock(tmp_path, heartbeat_s=1, stale_s=60, log=lambda m: None)
    assert not lock.clear_stale()  # no lock
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    now = time.time()
    for record, gone in [
        (_lock_record(dead.pid, now), True),  # its pid on this host is dead
        (_lock_record(7, now - 1000, host="elsewhere"), True),  # silent for longer than stale_s
        (_lock_record(os.getpid(), now), False),  # a live holder on this host
        (_lock_record(7, now, host="elsewhere"), False),  # a fresh heartbeat from another node
    ]:
        (tmp_path / LOCK).write_text(record)
        assert lock.clear_stale() is gone, record
        assert (tmp_path / LOCK).exists() is not gone, record


def test_a_reused_stage_loses_the_lock_of_a_holder_killed_after_finishing(tmp_path, monkeypatch):
    """A holder SIGKILLed between writing done.json and releasing its lock leaves both: the next
    run reuses the stage (without locking it) and removes the dead holder's lock, not a live one's."""
    cfg = compose_config("pipeline", ["preset=smoke", f"stages_dir={tmp_path / 'stages'}"])
    store = StageStore(cfg["stages_dir"])
    folders = {name: store.folder(name, p) for name, p in stage_configs(cfg).items()}
    for folder in folders.values():
        StageStore.finish(folder, {"finished": True})
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (folders["vae"] / LOCK).write_text(_lock_record(dead.pid, time.time()))
    (folders["mdnrnn"] / LOCK).write_text(_lock_record(os.getpid(), time.time()))
    fake = SimpleNamespace(check=lambda cfg: None, INPUTS=())  # no stage runs: all are finished
    monkeypatch.setattr(pipeline, "stage_module", lambda name: fake)
    results = run_pipeline(cfg, tmp_path / "run", log=lambda m: None)
    assert set(results) == set(folders) and all(r["reused"] for r in results.values())
    assert not (folders["vae"] / LOCK).exists()
    assert (folders["mdnrnn"] / LOCK).exists()  # a live holder's lock stays


def test_a_whole_float_keys_as_its_integer():
    """reward.w=1 given on the command line (an int) keys the stage as the config's w: 1.0."""
    base = compose_config("pipeline", ["preset=smoke"])
    as_int = compose_config("pipeline", ["preset=smoke", "reward.w=1"])
    assert isinstance(as_int["reward"]["w"], int) and base["reward"]["w"] == 1.0
    keys = {name: pipeline.config_key(p) for name, p in stage_configs(base).items()}
    assert keys == {name: pipeline.config_key(p) for name, p in stage_configs(as_int).items()}
    other = compose_config("pipeline", ["preset=smoke", "reward.w=1.5"])
    assert pipeline.config_key(stage_configs(other)["ddqn"]) != keys["ddqn"]
    assert pipeline.config_key({"a": [2.0, {"b": 0.5}]}) == pipeline.config_key(
        {"a": [2, {"b": 0.5}]}
    )


def test_the_store_records_no_code_for_a_finished_stage_that_lost_its_stage_json(tmp_path):
    store = StageStore(tmp_path / "stages")
    folder = store.folder("collect", {"x": 1})
    assert store.git(folder) is not None  # the code of now starts it
    (folder / "done.json").write_text("{}")
    (folder / "stage.json").unlink()
    assert store.folder("collect", {"x": 1}) == folder and store.git(folder) is None
    (tmp_path / "a_file").write_text("")
    with pytest.raises(ValueError, match=r"'stages_dir': .*a_file is a file, not a folder"):
        StageStore(tmp_path / "a_file")
