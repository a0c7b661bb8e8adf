"""A job for ``tests/test_evaluation.py::test_rollout_workers_start_inside_a_joblib_job``, in a
module of its own so that the loky worker that runs it imports little (not the test module)."""

from __future__ import annotations

import os

from ptdrl.evaluation.workers import RolloutPool, RolloutSetup


def pid_and_seed(setup: RolloutSetup) -> tuple[int, int]:
    """A rollout task: the worker's pid and the seed of the setup it received."""
    return os.getpid(), setup.seed


def pool_in_a_job() -> tuple[int, tuple[int, int]]:
    """This job's pid and what a task in a 2-worker RolloutPool started here returned."""
    setup = RolloutSetup(cfg={}, episodes=1, seed=7, occ=None, fields=None)
    with RolloutPool(setup, workers=2, threads=1) as pool:  # (one task: one worker starts)
        return os.getpid(), pool.submit(pid_and_seed).result()
