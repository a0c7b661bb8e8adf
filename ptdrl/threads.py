"""Torch intra-op threads that give way to other processes (issue 21, item 3).

On Linux, torch's OpenMP is libgomp. Its threads spin while they wait for one another, so a
parallel region waits for the slowest thread. With 2 threads on 2 cores and another process
busy on one of them, one thread is descheduled, and every region waits for it. On the project's
2-core VM the DDQN benchmark (B = 64) then ran at 239 frames/s instead of 1,122, 4.7x slower.
With one thread it slowed down by only ~1.0-1.1x (697 -> 646 frames/s).
``OMP_WAIT_POLICY=PASSIVE`` avoids the collapse but costs ~30 % on an idle machine (796 frames/s).
(``docs/results/2026-12-22_eval_workers/``.)

:class:`ThreadGovernor` keeps the fast setting on an idle machine and gives way when other
processes keep cores busy. Every ``interval_s`` it reads the busy time of the cores this process
may run on (``/proc/stat``; the time of niced processes only where this one is niced too) and
its own CPU time (``/proc/self/stat``). The difference is what other processes used. It then
runs ``min(max_threads, round(cores - others))`` torch threads, and at least one. It lowers
the count at once and raises it only after two windows in a row agree. Nothing in torch,
TorchRL or libgomp adapts the thread count to the load, hence this class. Outside Linux (no
``/proc``) it keeps ``max_threads``.

The thread count changes float rounding, and with it a training run's results, where a
computation splits across threads. The off-policy stages (DDQN, TD3) therefore run their
gradient updates on one thread (:func:`pinned_threads`); their collection is the same on 1 and 2
threads. A DDQN run of 20,480 frames on the default stages' world model ended with the same
networks, optimizer and replay data on 1 and on 2 threads, in fp32 and in bf16. Before the pin,
the first action that differed came after ~170 updates. The pin cost 2-4 % of the DDQN
benchmark's frames/s (the median of 7 alternating rounds;
``docs/results/2026-12-24_throughput_before_after/``; ``tests/test_ddqn.py`` checks the pin on
a toy). The VAE stage's weights differ on 1 and 2 threads after one epoch, so with
``follow_load`` they depend on the load. It is not pinned: one thread takes 1.7x as long per
epoch (37.5 against 22 s on the default collection,
``docs/results/2026-12-25_eval_overheads/``). The MDN-RNN's weights were the same over 300 steps,
and the classifier was not checked. Set ``<stage>.follow_load=false`` for a run that replays
bit for bit.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

log = logging.getLogger(__name__)

_TICKS_PER_S = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _cores() -> list[int]:
    try:
        return sorted(os.sched_getaffinity(0))
    except AttributeError:  # (not Linux)
        return list(range(os.cpu_count() or 1))


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, e.g. under taskset or a cgroup)."""
    return len(_cores())


def _own_nice() -> int:
    """This process's nice value (0 where the OS cannot tell)."""
    try:
        return os.getpriority(os.PRIO_PROCESS, 0)
    except (AttributeError, OSError):
        return 0


def busy_ticks_of(stat: str, cores: list[int], count_nice: bool) -> int:
    """Busy clock ticks of ``cores`` in the text of ``/proc/stat``: user, system, irq, softirq and
    steal, and nice only with ``count_nice`` (idle and iowait never)."""
    wanted, busy = {f"cpu{c}" for c in cores}, 0
    for line in stat.splitlines():
        name, *fields = line.split()
        if name in wanted:
            ticks = [int(x) for x in fields]
            busy += sum(ticks[:8]) - ticks[3] - ticks[4]  # user..steal, less idle and iowait
            busy -= 0 if count_nice else ticks[1]
    return busy


def _busy_ticks(cores: list[int], count_nice: bool) -> int | None:
    """Busy clock ticks of ``cores`` since boot (:func:`busy_ticks_of`), or None."""
    try:
        return busy_ticks_of(Path("/proc/stat").read_text(), cores, count_nice)
    except OSError:
        return None


def _own_ticks() -> int | None:
    """This process's user + system clock ticks (all its threads), or None."""
    try:
        text = Path("/proc/self/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()  # (the command name may hold spaces)
    return int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of proc(5))


class ThreadGovernor:
    """Sets torch's intra-op threads to ``max_threads`` less the cores that other processes
    keep busy (see the module). Call :meth:`update` often (e.g. once per collector batch): it
    does nothing until ``interval_s`` has passed since the last window."""

    def __init__(self, max_threads: int, interval_s: float = 2.0, name: str = "") -> None:
        if max_threads < 1 or not interval_s > 0:
            raise ValueError(
                f"ThreadGovernor: need max_threads >= 1 and interval_s > 0, got {max_threads}, {interval_s}"
            )
        self.max_threads, self.interval_s, self.name = int(max_threads), float(interval_s), name
        self.cores = _cores()
        # Processes with a positive nice value hardly slow a process at nice 0 (the scheduler
        # gives a nice-19 thread ~1.5 % of a core beside it): their time counts as busy only
        # where this process is niced too (its own time is then in the same column).
        self.count_nice = _own_nice() > 0
        self.threads = self.max_threads
        self._raise_votes = 0
        torch.set_num_threads(self.threads)
        self._window = self._sample()

    def _sample(self) -> tuple[float, int, int] | None:
        busy, own = _busy_ticks(self.cores, self.count_nice), _own_ticks()
        if busy is None or own is None:
            return None
        return time.monotonic(), busy, own

    def others(self, now: tuple[float, int, int]) -> float:
        """Cores that other processes kept busy since the window began."""
        t0, busy0, own0 = self._window
        t1, busy1, own1 = now
        seconds = max(t1 - t0, 1e-9)
        return max(0.0, ((busy1 - busy0) - (own1 - own0)) / _TICKS_PER_S / seconds)

    def update(self) -> int:
        """The thread count now in force (changed if a window ended and the load asks for it)."""
        if self._window is None or time.monotonic() - self._window[0] < self.interval_s:
            return self.threads
        now = self._sample()
        if now is None:
            return self.threads
        others = self.others(now)
        self._window = now
        want = max(1, min(self.max_threads, round(len(self.cores) - others)))
        if want < self.threads:
            self._set(want, others)
        elif want > self.threads:
            self._raise_votes += 1
            if self._raise_votes >= 2:
                self._set(want, others)
        else:
            self._raise_votes = 0
        return self.threads

    def _set(self, threads: int, others: float) -> None:
        self.threads, self._raise_votes = threads, 0
        torch.set_num_threads(threads)
        log.info(
            f"[{self.name or 'threads'}] {threads} torch thread{'s' if threads > 1 else ''}: "
            f"other processes kept {others:.1f} of {len(self.cores)} cores busy"
        )


# The governor of the stage running in this process (torch's thread count is process-wide too).
_ACTIVE: ThreadGovernor | None = None


def use_threads(num_threads: int, follow_load: bool, name: str = "") -> None:
    """Set torch's intra-op threads for a stage: ``num_threads``, and with ``follow_load`` at most
    that many, adjusted to the load at each :func:`tick` (it replaces an earlier stage's)."""
    global _ACTIVE
    torch.set_num_threads(num_threads)
    _ACTIVE = ThreadGovernor(num_threads, name=name) if follow_load else None


def tick() -> None:
    """Let the stage's governor adjust the threads (cheap: call once per batch of work)."""
    if _ACTIVE is not None:
        _ACTIVE.update()


@contextmanager
def pinned_threads(num_threads: int) -> Iterator[None]:
    """torch's intra-op threads set to ``num_threads`` inside the block, and back to the count
    before it on leaving (also on an error): a computation whose results must not depend on
    the count that a :class:`ThreadGovernor` chose (see the module)."""
    before = torch.get_num_threads()
    if before != num_threads:
        torch.set_num_threads(num_threads)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)
