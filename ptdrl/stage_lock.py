"""An exclusive lock on a stage folder that concurrent jobs can share: processes of one machine
or jobs of a cluster on a shared file system.

The lock is a file, ``<folder>/lock.json``, created with ``O_CREAT | O_EXCL`` (atomic on local
file systems and on NFS v3+), holding its owner (host, pid, a random token). While it holds the
lock, the owner's heartbeat thread rewrites the file every ``heartbeat_s`` seconds. A waiter
takes over a lock whose holder is gone: one on its own host whose process is dead (at once;
a live one, e.g. stopped with Ctrl-Z, keeps its lock), or one on another host whose heartbeat is
older than ``stale_s`` seconds (a holder that was killed, or lost its node). A holder whose
lock was taken over all the same (paused past ``stale_s`` on another node) finds out at its next
heartbeat: it stops beating, and :meth:`StageLock.check_held` raises before it would mark the
stage finished. ``fcntl`` locks would not do: they are not reliable on every shared file system
and do not say who holds them; nothing in the ecosystem's standard stack (TorchRL, Hydra,
submitit) offers a lock on a folder, so it is written here.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

LOCK = "lock.json"
_log = logging.getLogger(__name__)


class StageLock:
    """``with StageLock(folder): ...`` holds ``folder``'s lock for the block (waiting for it)."""

    def __init__(
        self,
        folder: str | Path,
        heartbeat_s: float = 10.0,
        stale_s: float = 120.0,
        poll_s: float = 1.0,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if not 0 < heartbeat_s < stale_s:
            raise ValueError(f"need 0 < heartbeat_s < stale_s, got {heartbeat_s}, {stale_s}")
        self.path = Path(folder) / LOCK
        self.heartbeat_s, self.stale_s, self.poll_s = heartbeat_s, stale_s, poll_s
        self.log = log or _log.info
        self.owner = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "start": _process_start(os.getpid()),  # (tells a reused pid from the holder)
            "token": secrets.token_hex(8),
        }
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None
        self.lost_to: dict | None = None  # who took the lock over while it was ours

    def __enter__(self) -> StageLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def acquire(self) -> None:
        """Wait until the lock is ours (no deadline: a slow holder makes a waiter slow)."""
        waited = False
        while not self.try_acquire():
            if not waited:
                holder = self._read()
                who = _who(holder) if holder else "another job"
                self.log(f"[lock] {self.path.parent.name}: waiting for {who}")
                waited = True
            time.sleep(self.poll_s)

    def try_acquire(self) -> bool:
        """Take the lock if it is free or its holder is gone, without waiting: whether it is ours
        now."""
        for _ in range(2):  # again after removing a stale lock, or one released meanwhile
            if self._try_create():
                self._stop.clear()
                self._beat = threading.Thread(target=self._heartbeat, daemon=True)
                self._beat.start()
                return True
            holder = self._read()
            if holder is not None:
                if not self._is_stale(holder):
                    return False
                self.log(f"[lock] {self.path.parent.name}: taking over from {_who(holder)}")
                self._break(holder)
        return False

    def clear_stale(self) -> bool:
        """Remove the lock if its holder is gone, without taking it: whether it was removed. For a
        finished stage whose holder was killed after it wrote the stage's ``done.json`` and before
        it released the lock; later jobs reuse that stage without locking, so nothing else would
        remove the dead holder's file."""
        holder = self._read()
        if holder is None or not self._is_stale(holder):
            return False
        self.log(f"[lock] {self.path.parent.name}: removing the lock of {_who(holder)} (gone)")
        self._break(holder)
        return not self.path.exists()

    def check_held(self) -> None:
        """Raise ``RuntimeError`` if another job took this lock over (see the module): the
        stage's results in the folder may be theirs as much as ours, so they are not ours to
        mark finished."""
        holder = self._read()
        if self.lost_to is not None or (holder or {}).get("token") != self.owner["token"]:
            who = _who(self.lost_to or holder or {})
            raise RuntimeError(
                f"[lock] {self.path.parent}: {who} took this job's lock over (this job was "
                "paused longer than stage_lock.stale_s?); its results are not marked finished"
            )

    def release(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
            self._beat = None
        holder = self._read()
        if holder is not None and holder.get("token") == self.owner["token"]:
            self.path.unlink(missing_ok=True)

    # --- internals ---------------------------------------------------------------------------

    def _try_create(self) -> bool:
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w") as f:
            json.dump(self.owner | {"beat": time.time()}, f)
        return True

    def _read(self) -> dict | None:
        """The holder's record; None if the lock is gone or half written (treated as held, and
        as stale once its file is older than ``stale_s``)."""
        try:
            holder = json.loads(self.path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, json.JSONDecodeError):
            try:
                return {"beat": self.path.stat().st_mtime}
            except FileNotFoundError:
                return None
        return holder if isinstance(holder, dict) else {"beat": self.path.stat().st_mtime}

    def _is_stale(self, holder: dict) -> bool:
        if holder.get("host") == self.owner["host"] and isinstance(holder.get("pid"), int):
            pid = holder["pid"]
            start = holder.get("start")
            return not _pid_alive(pid) or (start is not None and _process_start(pid) != start)
        return time.time() - float(holder.get("beat", 0.0)) > self.stale_s

    def _break(self, holder: dict) -> None:
        """Remove a stale lock, unless it changed since it was read (its holder came back)."""
        if self._read() == holder:
            self.path.unlink(missing_ok=True)

    def _heartbeat(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            holder = self._read()
            if (holder or {}).get("token") != self.owner["token"]:  # taken over: stop
                self.lost_to = holder or {}
                _log.error(
                    "[lock] %s: %s took this job's lock over", self.path.parent, _who(holder or {})
                )
                return
            tmp = self.path.with_name(f"{LOCK}.{self.owner['token']}")
            tmp.write_text(json.dumps(self.owner | {"beat": time.time()}))
            os.replace(tmp, self.path)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _process_start(pid: int) -> int | None:
    """The process's start time (clock ticks since boot, ``/proc/<pid>/stat`` field 22), or
    None where there is no ``/proc`` or no such process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(
        stat.rpartition(")")[2].split()[19]
    )  # (after the command name, which may hold spaces)


def _who(holder: dict) -> str:
    return f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}"
