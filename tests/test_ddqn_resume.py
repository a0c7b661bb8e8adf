"""A real ``experiments/ddqn.py`` process, SIGKILLed at random points and resumed,
ends with the frames, updates and per-batch rows that the schedule gives an uninterrupted run
(computed here by hand), and with what an uninterrupted run of the same config ends with, bit
for bit: its episodes, replay buffer and networks (the episodes in flight continue).

No wall-clock limits: the kill waits for its batch however long it takes, so a slow machine
makes the test slower, never failing. The simulator and the gradient step run eagerly
(compiling would triple the run; the compiled step is checked in test_ddqn.py)."""

from __future__ import annotations

import csv
import math
import random
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import SMALL_HOUSE, experiment_command

from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
from ptdrl.modules.vae import ConvVAE, save_vae
from ptdrl.policies.learned import CHECKPOINT, read_ddqn_checkpoint

REPO = Path(__file__).resolve().parents[1]
TOTAL = 800  # frames: 4 envs x 10 steps per batch -> 20 batches, checkpoints every 200


def _tiny_world_model(tmp: Path) -> tuple[Path, Path]:
    torch.manual_seed(0)
    vae, rnn = tmp / "vae.pt", tmp / "mdnrnn.pt"
    save_vae(ConvVAE(latent_dim=8, channels=(8, 16, 32, 64)), vae)
    save_mdnrnn(MDNRNN(latent_dim=8, hidden=16, gaussians=2), rnn)
    return vae, rnn


def _command(vae: Path, rnn: Path, run_dir: Path) -> list[str]:
    """The ddqn stage's entry point; a run folder that holds a checkpoint is resumed."""
    return experiment_command(
        "ddqn.py",
        f"inputs.vae={vae}",
        f"inputs.mdnrnn={rnn}",
        "ddqn.num_envs=4",
        *SMALL_HOUSE,  # a map whose goal fields are planned in 0.1 s
        "crowd.num_humans=2",
        "env.episode.max_steps=60",
        f"ddqn.total_frames={TOTAL}",
        "ddqn.steps_per_batch=10",
        "ddqn.learning_starts=200",
        "ddqn.updates_per_frame=0.25",
        "ddqn.batch_size=32",
        "ddqn.buffer_capacity=4000",
        "ddqn.checkpoint_every=200",
        "ddqn.report.episodes=0",
        "ddqn.curve.every=0",  # no greedy curve (its resume: test_ddqn.py)
        "ddqn.num_threads=1",
        "ddqn.compile=false",
        "env.compile=false",
        "progress=false",
        f"hydra.run.dir={run_dir}",
    )


def _start(cmd: list[str], log: Path) -> subprocess.Popen:
    """The run in the background, its stdout and stderr into ``log`` (a pipe could fill up)."""
    with log.open("w") as f:
        return subprocess.Popen(cmd, cwd=REPO, stdout=f, stderr=subprocess.STDOUT)


def _log(log: Path) -> str:
    return log.read_text()[-6000:]


def _finish(proc: subprocess.Popen, log: Path) -> None:
    assert proc.wait() == 0, _log(log)  # no timeout: slow is not a failure


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _logged_batches(run_dir: Path) -> int:
    """The batches the run has logged so far (one row each in TorchRL's CSV log)."""
    try:
        return len((run_dir / "logs/ddqn/scalars/fps.csv").read_text().splitlines())
    except OSError:  # not written yet
        return 0


def _kill_and_resume(tmp: Path) -> tuple[Path, Path, str]:
    """A run SIGKILLed twice at random points, then resumed, and an uninterrupted run of the same
    config: their run folders, and where the kills came. The first kill comes after a random one
    of the batches 1-4 of 20, before the first checkpoint (batch 5): the next run starts afresh;
    the second after a random one of the batches 6-16, between two checkpoints: the last run
    resumes. Each a random fraction of a batch on, in the middle of collecting or updating (the
    seed of the points is in the tests' messages)."""
    vae, rnn = _tiny_world_model(tmp)
    whole, whole_log = tmp / "whole", tmp / "whole.log"
    _finish(_start(_command(vae, rnn, whole), whole_log), whole_log)
    # A batch's length on this machine (the uninterrupted run's median), so that a kill lands
    # within a batch, never past the run's end, however fast or slow the machine is.
    batch_s = statistics.median(
        float(r["collect_s"]) + float(r["update_s"]) for r in _rows(whole / "metrics.csv")
    )
    seed = random.randrange(2**32)
    rng = random.Random(seed)
    points = [(rng.randint(1, 4), rng.random()), (rng.randint(6, 16), rng.random())]
    where = " then ".join(f"after batch {b} + {u:.2f} batch" for b, u in points)
    where += f" (seed {seed}; a batch {batch_s:.3f} s)"
    killed = tmp / "killed"
    for i, (after, within) in enumerate(points):
        log = tmp / f"killed{i}.log"
        proc = _start(_command(vae, rnn, killed), log)
        while _logged_batches(killed) < after and proc.poll() is None:  # no deadline
            time.sleep(0.01)
        time.sleep(within * batch_s)
        proc.kill()  # SIGKILL: no handler, no flush
        assert proc.wait() == -9, f"kills {where}: run {i} ended first:\n" + _log(log)
        ckpt = killed / CHECKPOINT
        where += f"; checkpoint at kill {i}: {ckpt.exists()}"  # (False at the first unless its
        # batches ran faster than the uninterrupted run's: then a resume is tested twice)
    assert 0 < read_ddqn_checkpoint(ckpt)["counters"]["frames"] < TOTAL, where

    resume_log = tmp / "resume.log"
    _finish(_start(_command(vae, rnn, killed), resume_log), resume_log)
    return killed, whole, where


@pytest.mark.slow
@pytest.mark.background(run=_kill_and_resume)
def test_sigkill_then_resume_matches_uninterrupted_run(background):
    """The schedule of an uninterrupted run, by hand: batches of 4 envs x 10 steps (40 frames)
    up to 800 frames, and after each batch floor(0.25 (frames - 200)) updates in all."""
    killed, _, where = background
    frames = list(range(40, TOTAL + 1, 40))
    updates = [max(0, math.floor(0.25 * (f - 200))) for f in frames]
    counters = read_ddqn_checkpoint(killed / CHECKPOINT)["counters"]
    assert (counters["frames"], counters["updates"], counters["batches"]) == (
        TOTAL,
        updates[-1],
        len(frames),
    )
    rows = _rows(killed / "metrics.csv")
    assert [int(r["frames"]) for r in rows] == frames, where
    assert [int(r["updates"]) for r in rows] == updates
    # The TorchRL CSV logs of the killed run hold each step once (rows after the last
    # checkpoint were logged, then dropped on resume and logged again).
    steps = [int(line.split(",")[0]) for line in (killed / "logs/ddqn/scalars/fps.csv").open()]
    assert steps == sorted(set(steps)) and len(steps) == TOTAL // 40, where


def _same(a, b, where: str = "") -> None:
    """Equal nested checkpoint contents: tensors bit for bit."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), where
    elif isinstance(a, np.ndarray):  # (numpy's RNG state)
        assert np.array_equal(a, b), where
    elif hasattr(a, "capacity") and hasattr(a, "at"):  # PER's sum and min trees (C++ objects)
        index = np.arange(a.capacity)
        assert np.array_equal(a.at(index), b.at(index)), where
    elif isinstance(a, dict):
        assert set(a) == set(b), (where, set(a) ^ set(b))
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    else:
        assert a == b or (a != a and b != b), (where, a, b)  # (NaN == NaN here)


@pytest.mark.slow
@pytest.mark.background(run=_kill_and_resume)
def test_sigkill_then_resume_repeats_the_uninterrupted_run_bit_for_bit(background):
    killed, whole, where = background
    assert _rows(killed / "episodes.csv") == _rows(whole / "episodes.csv"), where
    assert len(_rows(whole / "episodes.csv")) >= 8  # episodes of 60 steps ended on the way
    a, b = read_ddqn_checkpoint(killed / CHECKPOINT), read_ddqn_checkpoint(whole / CHECKPOINT)
    count = ("frames", "updates", "batches", "episodes")  # (not elapsed_s: wall-clock)
    assert [a["counters"][k] for k in count] == [b["counters"][k] for k in count]
    for key in ("episodes", "rng", "actor", "loss_module", "optimizer", "updater_counter"):
        _same(a[key], b[key], key)

    # The replay buffer: its transitions (the storage past its length is unwritten memory) and
    # its sampler (PER's sum and min trees) and writer.
    def written(tree, n):
        if isinstance(tree, dict):
            return {k: written(v, n) for k, v in tree.items()}
        return tree[:n] if isinstance(tree, torch.Tensor) else tree

    for ckpt in (a, b):
        storage = ckpt["buffer"]["_storage"]
        storage["_storage"] = written(storage["_storage"], storage["_len"])
    _same(a["buffer"], b["buffer"], "buffer")
