"""Smoke run of the three world-model stages through their Hydra entry points (CI):
collect -> train_vae -> train_mdnrnn on a few hundred steps of the crowded hospital."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import torch

from ptdrl.collectors.dataset import load_dataset
from ptdrl.modules.mdnrnn import load_mdnrnn
from ptdrl.modules.vae import load_vae

REPO = Path(__file__).resolve().parents[1]


def run(script: str, *overrides: str) -> str:
    cmd = [sys.executable, str(REPO / "experiments" / script), *overrides]
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-4000:]
    return out.stdout


def test_collect_vae_mdnrnn_smoke(tmp_path):
    data = tmp_path / "collect" / "dataset"
    run(
        "collect.py",
        "total_frames=480",
        "batch_size=8",
        "frames_per_batch=160",
        "crowd.num_humans=6",
        f"output={data}",
        f"hydra.run.dir={tmp_path / 'collect'}",
    )
    rows = load_dataset(data)
    assert rows.shape[0] == 480 and rows["costmap"].dtype == torch.uint8
    vae_dir = tmp_path / "vae"
    run("train_vae.py", f"data={data}", "smoke=true", "progress=false", f"hydra.run.dir={vae_dir}")
    vae = load_vae(vae_dir / "vae.pt")
    assert (vae_dir / "reconstructions.png").is_file() and (vae_dir / "metrics.csv").is_file()
    rnn_dir = tmp_path / "mdnrnn"
    run(
        "train_mdnrnn.py",
        f"dataset={data}",
        f"vae={vae_dir / 'vae.pt'}",
        "train.max_steps=40",
        "train.eval_every=20",
        "train.seq_len=16",
        f"hydra.run.dir={rnn_dir}",
    )
    results = json.loads((rnn_dir / "results.json").read_text())
    assert results["test_nll_mdnrnn"] == results["test_nll_mdnrnn"]  # a finite number, not NaN
    rnn = load_mdnrnn(rnn_dir / "mdnrnn.pt")
    z = vae.encode(rows["costmap"][:4].float() / 100)[0]
    out = rnn.step(z, torch.zeros(4, 3), None)
    assert out[3][0].shape == (4, rnn.hidden)
