"""Smoke run of the three world-model stages through their Hydra entry points (CI):
collect -> vae -> mdnrnn on a few hundred steps in the AWS small house with 6 humans."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch
from conftest import SMALL_HOUSE, compose_config, run_experiment

from ptdrl.collectors.dataset import load_dataset
from ptdrl.collectors.splits import split_episodes
from ptdrl.modules.mdnrnn import load_mdnrnn
from ptdrl.modules.vae import load_vae
from ptdrl.training.mdnrnn import load_latents

REPO = Path(__file__).resolve().parents[1]


def _three_stages(tmp: Path) -> tuple[Path, Path, Path]:
    """collect -> vae -> mdnrnn through their entry points: the three run folders."""
    collect_dir, vae_dir, rnn_dir = tmp / "collect", tmp / "vae", tmp / "mdnrnn"
    run_experiment(
        "collect.py",
        "collect.total_frames=480",
        "collect.batch_size=8",
        "collect.frames_per_batch=160",
        "collect.num_threads=1",
        *SMALL_HOUSE,  # a map whose goal fields are planned in 0.1 s
        "crowd.num_humans=6",
        "env.compile=false",  # compiling would outlast this tiny collection
        "progress=false",
        f"hydra.run.dir={collect_dir}",
    )
    run_experiment(
        "vae.py",
        f"inputs.collect={collect_dir}",
        "vae.smoke=true",
        "vae.num_threads=1",
        "vae.vae.latent_dim=8",  # a small network: the stages' wiring is under test here
        "vae.vae.channels=[8,16,32,64]",
        "progress=false",
        f"hydra.run.dir={vae_dir}",
    )
    run_experiment(
        "mdnrnn.py",
        f"inputs.collect={collect_dir}",
        f"inputs.vae={vae_dir}",
        "mdnrnn.train.max_steps=40",
        "mdnrnn.train.eval_every=20",
        "mdnrnn.train.seq_len=16",
        "mdnrnn.num_threads=1",
        "mdnrnn.mdnrnn.latent_dim=8",
        "mdnrnn.mdnrnn.hidden=32",
        "progress=false",
        f"hydra.run.dir={rnn_dir}",
    )
    return collect_dir, vae_dir, rnn_dir


@pytest.mark.slow
@pytest.mark.background(run=_three_stages)
def test_collect_vae_mdnrnn_smoke(background):
    collect_dir, vae_dir, rnn_dir = background
    rows = load_dataset(collect_dir / "dataset")
    assert rows.shape[0] == 480 and rows["costmap"].dtype == torch.uint8
    vae = load_vae(vae_dir / "vae.pt")
    assert (vae_dir / "reconstructions.png").is_file() and (vae_dir / "metrics.csv").is_file()
    results = json.loads((rnn_dir / "results.json").read_text())
    # The MDN-RNN's held-out NLL: finite numbers, one per latent dim, and their mean.
    per_dim = results["test_nll_mdnrnn_per_dim"]
    assert len(per_dim) == vae.latent_dim and all(math.isfinite(v) for v in per_dim)
    assert results["test_nll_mdnrnn"] == pytest.approx(sum(per_dim) / len(per_dim), rel=1e-5)
    # The cached latents are the VAE means of the collected cost-maps / 100, in the rows' order.
    latents = load_latents(rnn_dir / "latents.pt")
    with torch.no_grad():
        z = vae.encode(rows["costmap"].float() / 100)[0]
    torch.testing.assert_close(latents["z"], z, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(
        latents["action_feat"], torch.cat([rows["cmd_vel"], rows["inflation_radius"]], -1)
    )
    # The persistence baseline z_{t+1} ~ N(z_t, sigma^2), by hand from the rows: sigma^2 is the
    # mean squared step of the training episodes, the reported NLL that of the test episodes.
    mc = compose_config("mdnrnn")["mdnrnn"]
    tc = mc["train"]
    split = split_episodes(rows["episode"], tc["val_fraction"], tc["test_fraction"], mc["seed"])
    assert {k: len(v) for k, v in split.items()} == results["episodes"]

    def steps(episodes):
        deltas = []
        for e in episodes.tolist():
            i = torch.nonzero(rows["episode"] == e)[:, 0]
            i = i[torch.argsort(rows["step"][i])]
            consecutive = rows["step"][i[1:]] == rows["step"][i[:-1]] + 1
            deltas.append((z[i[1:]] - z[i[:-1]])[consecutive].double())
        return torch.cat(deltas)

    var = steps(split["train"]).square().mean(0).clamp_min(math.exp(-14))  # sigma >= e^-7
    test = steps(split["test"])
    assert results["test_transitions"] == test.shape[0]
    nll = (0.5 * test.square() / var + 0.5 * torch.log(2 * math.pi * var)).mean(0)
    torch.testing.assert_close(
        torch.tensor(results["persistence_var"]).double(), var, rtol=1e-3, atol=1e-8
    )
    torch.testing.assert_close(
        torch.tensor(results["test_nll_persistence_per_dim"]).double(), nll, rtol=1e-3, atol=1e-3
    )
    rnn = load_mdnrnn(rnn_dir / "mdnrnn.pt")
    z = vae.encode(rows["costmap"][:4].float() / 100)[0]
    out = rnn.step(z, torch.zeros(4, 3), None)
    assert out[3][0].shape == (4, rnn.hidden)
