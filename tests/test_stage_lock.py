"""The stage lock with real processes: mutual exclusion, one computation for concurrent jobs, a
SIGKILLed holder taken over; and the staleness rules."""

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
    # a foreign, long-silent lock is taken over at once
    (tmp_path / LOCK).write_text(json.dumps({"host": "elsewhere", "pid": 7, "beat": now - 1000}))
    with StageLock(tmp_path, heartbeat_s=1, stale_s=60, log=lambda m: None) as held:
        assert json.loads((tmp_path / LOCK).read_text())["token"] == held.owner["token"]
    assert not (tmp_path / LOCK).exists()
