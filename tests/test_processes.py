"""The simulator in worker processes: TorchRL's ParallelEnv with its default start method gives
the serial env's steps; a forked child refuses at once with what to do (it would hang)."""

from __future__ import annotations

import functools
import multiprocessing as mp
import queue

import pytest
import torch
from conftest import SMALL_HOUSE, compose_config
from torchrl.envs import ParallelEnv

from ptdrl.envs.factory import make_nav_env

OVERRIDES = [*SMALL_HOUSE, "crowd.num_humans=3", "env.compile=false", "env.episode.max_steps=40"]
# Composed at import: Hydra's global state is not for two threads (the background run's and the
# in-process tests') at once.
CFG = compose_config("nav", OVERRIDES)


def _build_in_child(cfg: dict, out: mp.Queue) -> None:
    try:
        make_nav_env(cfg, batch_size=2)
        out.put("built")
    except RuntimeError as err:
        out.put(str(err))


def test_a_forked_child_refuses_to_build_the_simulator():
    cfg = CFG
    torch.ones(64, 64) @ torch.ones(64, 64)  # torch has run in this (the parent) process
    ctx = mp.get_context("fork")
    out = ctx.Queue()
    child = ctx.Process(target=_build_in_child, args=(cfg, out))
    child.start()
    try:
        message = out.get(timeout=600)  # (no deadline in practice: it answers at once)
    except queue.Empty:
        child.kill()
        pytest.fail("the forked child neither built the env nor refused")
    child.join()
    assert "forked" in message and "spawn" in message, message


def _parallel_against_serial(tmp) -> dict:
    """2 workers of 2 envs each under TorchRL's default start method (spawn), and the same
    config built serially, stepped with the same actions: both sides' observations."""
    make = functools.partial(make_nav_env, CFG, 2)
    parallel = ParallelEnv(2, make)  # mp_start_method left to TorchRL (spawn)
    serial = [make(), make()]  # each worker builds the same env (same seed)
    actions = torch.tensor([[0, 3], [5, 1]])
    try:
        got, want = [parallel.reset()], [torch.stack([e.reset() for e in serial])]
        for _ in range(5):
            got[-1]["action"] = actions
            got.append(parallel.step(got[-1])["next"].clone())
            steps = []
            for i, env in enumerate(serial):
                td = want[-1][i].clone()
                td["action"] = actions[i]
                steps.append(env.step(td)["next"])
            want.append(torch.stack(steps))
    finally:
        parallel.close()
    keys = ("velocity", "costmap", "reward", "done", "min_dist")
    return {
        "got": [{k: td[k] for k in keys} for td in got[1:]],
        "want": [{k: td[k] for k in keys} for td in want[1:]],
    }


@pytest.mark.slow
@pytest.mark.background(run=_parallel_against_serial)
def test_parallel_env_with_the_default_start_method_steps_as_the_serial_env(background):
    for got, want in zip(background["got"], background["want"], strict=True):
        for key, value in want.items():
            torch.testing.assert_close(got[key], value, msg=key)
