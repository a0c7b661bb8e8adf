"""A real ``experiments/train_ddqn.py`` process, SIGKILLed after its first checkpoint and resumed,
ends with the frames, updates and per-batch rows of an uninterrupted run."""

from __future__ import annotations

import csv
import subprocess
import sys
import time
from pathlib import Path

import torch

from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
from ptdrl.modules.vae import ConvVAE, save_vae
from ptdrl.training.ddqn import CHECKPOINT, read_ddqn_checkpoint

REPO = Path(__file__).resolve().parents[1]
TOTAL = 1600  # frames: 4 envs x 10 steps per batch -> 40 batches


def _tiny_world_model(tmp: Path) -> tuple[Path, Path]:
    torch.manual_seed(0)
    vae, rnn = tmp / "vae.pt", tmp / "mdnrnn.pt"
    save_vae(ConvVAE(latent_dim=8, channels=(8, 16, 32, 64)), vae)
    save_mdnrnn(MDNRNN(latent_dim=8, hidden=16, gaussians=2), rnn)
    return vae, rnn


def _command(vae: Path, rnn: Path, run_dir: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        str(REPO / "experiments" / "train_ddqn.py"),
        f"vae={vae}",
        f"mdnrnn={rnn}",
        "num_envs=4",
        "crowd.num_humans=2",
        "env.episode.max_steps=60",
        f"ddqn.total_frames={TOTAL}",
        "ddqn.steps_per_batch=10",
        "ddqn.learning_starts=200",
        "ddqn.updates_per_frame=0.25",
        "ddqn.batch_size=32",
        "ddqn.buffer_capacity=4000",
        "ddqn.checkpoint_every=200",
        "report.episodes=0",
        "progress=false",
        "num_threads=1",
        f"hydra.run.dir={run_dir}",
        *extra,
    ]


def _run(cmd: list[str]) -> None:
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-4000:]


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_sigkill_then_resume_matches_uninterrupted_run(tmp_path):
    vae, rnn = _tiny_world_model(tmp_path)
    full, killed = tmp_path / "full", tmp_path / "killed"
    _run(_command(vae, rnn, full))

    proc = subprocess.Popen(
        _command(vae, rnn, killed),
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ckpt = killed / CHECKPOINT
    deadline = time.monotonic() + 240
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)  # kill between checkpoints, in the middle of collecting or updating
    proc.kill()  # SIGKILL: no handler, no flush
    assert proc.wait(timeout=30) == -9, "the run finished before it could be killed"
    at_kill = read_ddqn_checkpoint(ckpt)["counters"]
    assert 0 < at_kill["frames"] < TOTAL

    _run(_command(vae, rnn, killed, "resume=true"))

    a = read_ddqn_checkpoint(full / CHECKPOINT)["counters"]
    b = read_ddqn_checkpoint(ckpt)["counters"]
    for key in ("frames", "updates", "batches"):
        assert a[key] == b[key], key
    assert a["frames"] == TOTAL and a["updates"] == int(0.25 * (TOTAL - 200))
    rows_a, rows_b = _rows(full / "metrics.csv"), _rows(killed / "metrics.csv")
    assert [r["frames"] for r in rows_a] == [r["frames"] for r in rows_b]
    assert [r["updates"] for r in rows_a] == [r["updates"] for r in rows_b]
    # The TorchRL CSV logs of the killed run hold each step once (rows after the last
    # checkpoint were logged, then dropped on resume and logged again).
    steps = [int(line.split(",")[0]) for line in (killed / "logs/ddqn/scalars/fps.csv").open()]
    assert steps == sorted(set(steps)) and len(steps) == TOTAL // 40
