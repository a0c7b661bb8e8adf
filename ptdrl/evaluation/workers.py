"""Whole rollouts of one evaluation in worker processes, one per core (issue 21, item 4).

A rollout of a method on the evaluation's routes is a job of its own: it shares nothing with the
other methods' rollouts but the routes, which every one re-creates from the seed. On a machine
of ``n`` cores, ``n`` workers with one torch thread each roll out ``n`` methods at once. That
is faster than one process with ``n`` threads: the env's tensors are small (70 envs), and a
second intra-op thread speeds one step up by ~7 %. Each worker runs the code that the serial
path runs, on one thread, so its records are those of a serial evaluation with one thread.

TorchRL's ``ParallelEnv`` / multi-process collectors split one env's batch over processes and
step them in lockstep. Here the jobs are independent rollouts of different policies. Python's
``ProcessPoolExecutor`` with the ``spawn`` start method runs them. ``fork`` is unsafe once torch
has started its OpenMP threads (``ptdrl/envs/processes.py``).
"""

from __future__ import annotations

import copy
import ctypes
import importlib
import logging
import multiprocessing
import multiprocessing.queues
import os
import signal
import sys
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import torch

from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.threads import available_cores

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RolloutSetup:
    """What every rollout of one evaluation shares; sent once to each worker. ``cfg``: the
    evaluation env's config; ``episodes`` paired routes of seed ``seed``; the map ``occ`` and
    its goal ``fields``; ``classifier`` (``scan [B, beams] -> context [B]``, picklable, e.g. a
    module's bound ``predict``) or ``None``."""

    cfg: Mapping[str, Any]
    episodes: int
    seed: int
    occ: OccupancyMap
    fields: GoalFields
    classifier: Callable[[torch.Tensor], torch.Tensor] | None = None


def resolve_workers(workers: int | str, tasks: int, key: str = "workers") -> int:
    """``workers`` as a count: ``"auto"`` is one per available core; never more than ``tasks``
    and at least 1. A count below 1 or another string is an error naming the config ``key``."""
    if workers == "auto":
        n = available_cores()
    elif isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1:
        n = workers
    else:
        raise ValueError(f"config '{key}': must be 'auto' or an integer >= 1, got {workers!r}")
    return max(1, min(n, tasks))


# In a worker process: the setup its initializer received, and its torch threads.
_SETUP: RolloutSetup | None = None
_THREADS = 1


def _init_worker(setup: Any, threads: int, preload: tuple[str, ...] = ()) -> None:
    """A worker's start: its threads, and its setup; from the parent's queue if ``setup`` is one
    (a pool started before its setup was built, :meth:`RolloutPool.provide`): the worker first
    imports the modules ``preload`` (what its tasks run), then waits for the setup."""
    global _SETUP, _THREADS
    _THREADS = threads
    torch.set_num_threads(threads)
    if sys.platform == "linux":  # a worker ends with its parent (also a SIGKILLed one)
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if isinstance(setup, multiprocessing.queues.Queue):
        for name in preload:
            importlib.import_module(name)
        setup = setup.get()
    _SETUP = setup


def _no_op(setup: Any) -> None:
    """A task that only makes the pool start a worker (:meth:`RolloutPool.provide`)."""


def _run_task(fn: Callable[..., Any], args: tuple, *carried: Any) -> Any:
    """``fn(setup, *args)`` with the setup the task ``carried`` (a view's, :meth:`RolloutPool.on`)
    or else the one this worker got at its start."""
    # (numba's OpenMP layer may reset the process's threads on its first call: set them again)
    torch.set_num_threads(_THREADS)
    return fn(carried[0] if carried else _SETUP, *args)


def _standard_start_method() -> None:
    """Make this process's global start method ``spawn`` if it is not one of Python's own.

    A spawned child is told to use its parent's *global* start method, whatever context spawned
    it (``multiprocessing.spawn.get_preparation_data``). Inside a job of Hydra's joblib launcher
    that is ``loky``, which a plain child cannot resolve: every worker then died with "cannot
    find context for 'loky'" and the stage with ``BrokenProcessPool``."""
    if multiprocessing.get_start_method(allow_none=True) not in (
        None,
        *multiprocessing.get_all_start_methods(),
    ):
        multiprocessing.set_start_method("spawn", force=True)


class RolloutPool:
    """Runs tasks ``fn(setup, *args)`` (``fn`` a module-level function, ``args`` picklable;
    ``setup`` a :class:`RolloutSetup`, or one per map where a stage rolls out on several, or
    None where every task carries its own, through a view :meth:`on`): in
    this process when ``workers`` is 1 (at once, in ``submit``), else in ``workers`` spawned
    processes of ``threads`` torch threads each. While the pool is open, ``NUMBA_NUM_THREADS``
    and ``OMP_NUM_THREADS`` are set to ``threads`` in this process's environment (workers start
    on demand and inherit it); :meth:`close` restores them.

    ``deferred``: the setup comes later, by :meth:`provide`; the workers start at once and
    import the modules ``preload`` meanwhile (spawning and importing the evaluation's rollout
    code take a worker ~5 s, about as long as an evaluation's setup takes to build: its map's
    goal fields)."""

    def __init__(
        self,
        setup: RolloutSetup | tuple[RolloutSetup, ...] | None,
        workers: int = 1,
        threads: int = 1,
        deferred: bool = False,
        preload: tuple[str, ...] = (),
    ) -> None:
        if deferred and setup is not None:
            raise ValueError("RolloutPool: a deferred pool gets its setup from provide()")
        self.setup, self.workers = setup, int(workers)
        self.deferred = deferred  # (True until provide() gave the setup)
        self._executor: ProcessPoolExecutor | None = None
        self._setup_queue: multiprocessing.queues.Queue | None = None
        self._saved_env: dict[str, str | None] = {}
        self._view = False  # (a view of another pool's workers: see on())
        if self.workers > 1:
            threads_env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
            self._saved_env = {k: os.environ.get(k) for k in threads_env}
            os.environ.update(threads_env)
            _standard_start_method()
            context = multiprocessing.get_context("spawn")
            if deferred:
                self._setup_queue = context.Queue()
            self._executor = ProcessPoolExecutor(
                self.workers,
                mp_context=context,
                initializer=_init_worker,
                initargs=(self._setup_queue if deferred else setup, threads, preload),
            )
            if deferred:  # (the executor starts a worker per task while none is idle)
                for _ in range(self.workers):
                    self._executor.submit(_run_task, _no_op, ())

    def provide(self, setup: RolloutSetup | tuple[RolloutSetup, ...] | None) -> None:
        """Give a deferred pool its setup: each worker gets one copy (sent in the background)
        and then runs the tasks, which may be submitted at once."""
        if not self.deferred:
            raise RuntimeError("RolloutPool.provide: the pool already has its setup")
        self.setup, self.deferred = setup, False
        if self._setup_queue is not None:
            for _ in range(self.workers):  # (one get per worker, in its initializer)
                self._setup_queue.put(setup)

    @classmethod
    def for_stage(
        cls,
        setup: RolloutSetup | tuple[RolloutSetup, ...] | None,
        workers: int | str,
        num_threads: int,
        tasks: int,
        stage: str,
        deferred: bool = False,
        preload: tuple[str, ...] = (),
    ) -> RolloutPool:
        """The pool of a stage: ``workers`` (its config value, see :func:`resolve_workers`) for
        ``tasks`` rollouts, the stage's ``num_threads`` split among them (at least 1 each);
        logs the choice. ``deferred``, ``preload``: see the class."""
        n = resolve_workers(workers, tasks, f"{stage}.workers")
        threads = max(1, num_threads // n)
        log.info(
            f"[{stage}] {n} rollout process{'es' if n > 1 else ''}, {threads} torch "
            f"thread{'s' if threads > 1 else ''} each ({available_cores()} cores available)"
        )
        return cls(setup, n, threads, deferred, preload)

    def on(self, setup: RolloutSetup | tuple[RolloutSetup, ...]) -> RolloutPool:
        """A view of this pool's workers for another ``setup`` (e.g. the next map of an
        evaluation over several maps): its tasks carry ``setup`` (pickled with each task) instead
        of the one the workers got at their start. The workers, their torch threads and what
        they compiled (the simulator's kernels, shared by maps of one shape) stay; starting new
        workers per map cost ~30 s a map, most of a BARN world's evaluation. Closing the view
        leaves the workers running; close this pool."""
        view = copy.copy(self)
        view.setup, view._saved_env, view._view = setup, {}, True
        return view

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """``fn(setup, *args)``'s future (already done when the pool runs inline)."""
        if self.deferred:
            raise RuntimeError("RolloutPool.submit: a deferred pool needs provide() first")
        if self._executor is not None:
            carried = (self.setup,) if self._view else ()
            return self._executor.submit(_run_task, fn, args, *carried)
        future: Future = Future()
        try:
            future.set_result(fn(self.setup, *args))
        except BaseException as err:  # (raised again by future.result(), as a worker's would be)
            future.set_exception(err)
        return future

    def close(self) -> None:
        """Stop the workers (tasks not started are cancelled) and restore the environment (a
        view: nothing). It does not wait for the workers to exit (~3 s for processes that
        compiled torch code): they end on their own, and the interpreter waits for them at its
        exit."""
        if self._view:
            return
        if self._setup_queue is not None:
            if self.deferred:  # (closed before provide(): the workers wait for a setup)
                for _ in range(self.workers):
                    self._setup_queue.put(None)
            # (The queue itself stays while this pool does: a worker still starting unpickles
            # it, which needs the parent's copy.)
            self._setup_queue.cancel_join_thread()  # (exit even if a worker died unfed)
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None
        for key, value in self._saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        self._saved_env = {}

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
