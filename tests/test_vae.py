"""ConvVAE, its loss, reading the cost-map dataset and the VAE training (on a tiny real
collection, conftest's collected_dataset)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
from conftest import (
    COLLECTED,
    assert_rejects_checkpoint_config,
    assert_unreadable_checkpoints_fail,
    compose_config,
)
from tensordict import TensorDict
from torch import nn
from torch.distributions import Normal, kl_divergence

from ptdrl.collectors.costmaps import load_costmap_dataset
from ptdrl.collectors.dataset import load_dataset
from ptdrl.collectors.splits import split_by_episode
from ptdrl.losses.vae_loss import VAELoss, gaussian_kl
from ptdrl.modules.vae import ConvVAE, costmap_to_unit, load_vae, read_vae_checkpoint, save_vae

torch.set_num_threads(1)


import ptdrl.training.vae as train_vae_script  # noqa: E402

SMALL = (16, 32, 64, 128)  # channels of the quick models (the architecture is the same)
TINY = (8, 16, 32, 64)


@pytest.fixture(scope="module")
def dataset(collected_dataset) -> Path:
    return collected_dataset


def vae_cfg(data: Path, *overrides: str) -> dict:
    """What the vae stage passes to train_vae: its section of ``conf/vae.yaml`` (with
    ``overrides`` of it), the dataset folder and no progress bars."""
    cfg = compose_config("vae", [f"inputs.collect={data}", *(f"vae.{o}" for o in overrides)])
    return cfg["vae"] | {"data": str(data), "progress": False}


# ----------------------------------------------------------------------------- model


def test_convvae_shapes_follow_world_models():
    vae = ConvVAE()
    x = torch.rand(3, 1, 64, 64)
    sizes = []
    h = x
    for layer in vae.encoder:
        h = layer(h)
        if isinstance(layer, nn.Conv2d):
            sizes.append(tuple(h.shape[1:]))
    assert sizes == [(32, 31, 31), (64, 14, 14), (128, 6, 6), (256, 2, 2)]
    assert vae.flat_dim == 1024
    h = vae.fc_decode(torch.zeros(3, 32)).reshape(3, 1024, 1, 1)
    sizes = []
    for layer in vae.decoder:
        h = layer(h)
        if isinstance(layer, nn.ConvTranspose2d):
            sizes.append((tuple(h.shape[1:]), layer.kernel_size, layer.stride))
    assert sizes == [
        ((128, 5, 5), (5, 5), (2, 2)),
        ((64, 13, 13), (5, 5), (2, 2)),
        ((32, 30, 30), (6, 6), (2, 2)),
        ((1, 64, 64), (6, 6), (2, 2)),
    ]
    mu, logvar = vae.encode(x)
    assert mu.shape == logvar.shape == (3, 32)
    recon, mu2, _, z = vae(x)
    assert recon.shape == (3, 1, 64, 64) and z.shape == (3, 32)
    assert bool((recon > 0).all() and (recon < 1).all())
    torch.testing.assert_close(mu2, mu)
    assert not torch.equal(z, mu)  # sampled
    torch.testing.assert_close(vae(x, sample=False)[3], mu)
    with pytest.raises(ValueError, match=r"\[B, 1, 64, 64\]"):
        vae.encode(torch.rand(3, 64, 64))
    with pytest.raises(ValueError, match="in_size"):
        ConvVAE(in_size=96)


def test_costmap_to_unit_divides_ros_costs_by_100():
    raw = torch.tensor([0, 1, 50, 99, 100], dtype=torch.uint8)
    torch.testing.assert_close(costmap_to_unit(raw), torch.tensor([0, 0.01, 0.5, 0.99, 1.0]))
    unit = torch.tensor([0.0, 0.5])
    torch.testing.assert_close(costmap_to_unit(unit), unit)


# ----------------------------------------------------------------------------- loss


class FixedPosterior(nn.Module):
    """A stand-in VAE whose posterior and reconstruction are given."""

    def __init__(self, recon: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor):
        super().__init__()
        self.recon, self.mu, self.logvar = recon, mu, logvar
        self.latent_dim = mu.shape[-1]

    def forward(self, x):
        return self.recon, self.mu, self.logvar, self.mu


def test_kl_equals_torch_distributions_before_free_bits():
    g = torch.Generator().manual_seed(0)
    mu = 2 * torch.randn(64, 32, generator=g)
    logvar = torch.randn(64, 32, generator=g)
    reference = kl_divergence(Normal(mu, torch.exp(0.5 * logvar)), Normal(0.0, 1.0)).sum(-1)
    torch.testing.assert_close(gaussian_kl(mu, logvar), reference)

    x = torch.rand(64, 1, 64, 64, generator=g)
    stub = FixedPosterior(torch.rand(64, 1, 64, 64, generator=g), mu, logvar)
    out = VAELoss(stub, kl_tolerance=0.0)(TensorDict({"costmap": x}, batch_size=[64]))
    torch.testing.assert_close(out["loss_kl"], reference.mean())
    torch.testing.assert_close(out["kl"], reference.mean())


def test_free_bits_clamp_each_sample_at_tolerance_times_latent_dim():
    # Half the samples below the floor (posterior ~ prior), half far above it.
    mu = torch.cat([torch.zeros(4, 8), torch.full((4, 8), 3.0)])
    logvar = torch.zeros(8, 8)
    stub = FixedPosterior(torch.zeros(8, 1, 64, 64), mu, logvar)
    loss = VAELoss(stub, kl_tolerance=0.5)
    out = loss(TensorDict({"costmap": torch.zeros(8, 1, 64, 64)}, batch_size=[8]))
    kl = gaussian_kl(mu, logvar)  # 0 and 8 * 4.5 = 36 nats
    assert loss.kl_floor == 4.0
    torch.testing.assert_close(out["loss_kl"], torch.tensor((4 * 4.0 + 4 * 36.0) / 8))
    torch.testing.assert_close(out["kl"], kl.mean())


@pytest.mark.parametrize("kind", ["mse", "bce"])
def test_reconstruction_is_summed_over_pixels_and_averaged_over_the_batch(kind):
    g = torch.Generator().manual_seed(1)
    x = torch.rand(5, 1, 64, 64, generator=g)
    recon = torch.rand(5, 1, 64, 64, generator=g).clamp(0.01, 0.99)
    stub = FixedPosterior(recon, torch.zeros(5, 4), torch.zeros(5, 4))
    out = VAELoss(stub, reconstruction=kind)(TensorDict({"costmap": x}, batch_size=[5]))
    ref = F.mse_loss if kind == "mse" else F.binary_cross_entropy
    torch.testing.assert_close(out["loss_reconstruction"], ref(recon, x, reduction="sum") / 5)
    objective = sum(v for k, v in out.items() if k.startswith("loss_"))
    torch.testing.assert_close(objective, out["loss_reconstruction"] + out["loss_kl"])


def test_loss_keys_and_options_are_checked():
    vae = ConvVAE(latent_dim=4, channels=(4, 4, 4, 4))
    loss = VAELoss(vae)
    loss.set_keys(costmap=("obs", "costmap"))
    assert loss.in_keys == [("obs", "costmap")]
    td = TensorDict({"obs": {"costmap": torch.rand(2, 1, 64, 64)}}, batch_size=[2])
    out = loss(td)
    out["loss_reconstruction"].backward()
    assert vae.fc_mu.weight.grad is not None
    with pytest.raises(ValueError, match="reconstruction"):
        VAELoss(vae, reconstruction="l1")


# ----------------------------------------------------------------------------- data


def test_the_collected_dataset_is_what_the_vae_reads(dataset):
    data = load_costmap_dataset(dataset, size=64)  # the collector's folder, checked
    n = COLLECTED["envs"] * COLLECTED["steps"]
    spec = {
        "costmap": (torch.uint8, (n, 1, 64, 64)),
        "velocity": (torch.float32, (n, 2)),
        "cmd_vel": (torch.float32, (n, 2)),
        "inflation_radius": (torch.float32, (n, 1)),
        "action": (torch.int64, (n,)),
        "done": (torch.bool, (n, 1)),
        "terminated": (torch.bool, (n, 1)),
        "truncated": (torch.bool, (n, 1)),
        "context": (torch.int64, (n,)),
        "episode": (torch.int64, (n,)),
        "step": (torch.int64, (n,)),
    }
    for key, (dtype, shape) in spec.items():
        assert data[key].dtype == dtype and tuple(data[key].shape) == shape, key
    # no reward: the stage is shared by jobs that differ in reward.w (ptdrl/collectors/dataset.py)
    assert "reward" not in data.keys()
    costmap = data["costmap"]
    assert 0 < int(costmap.max()) <= 100  # ROS's 0-100, and some cost in view
    # The 60 x 60 rolling window is padded to 64 x 64 with free space.
    assert int(costmap[..., :2, :].max()) == 0 and int(costmap[..., -2:].max()) == 0
    # Every episode's steps count 0, 1, 2, ... and it ends by the time-out.
    for e in data["episode"].unique():
        steps = data["step"][data["episode"] == e]
        assert torch.equal(steps.sort().values, torch.arange(steps.numel()))
        assert steps.numel() <= COLLECTED["max_steps"]
    assert data["episode"].unique().numel() >= COLLECTED["envs"]


def test_split_by_episode_holds_out_whole_episodes():
    g = torch.Generator().manual_seed(0)
    episode = torch.arange(40).repeat_interleave(25)[torch.randperm(1000, generator=g)]
    train, val = split_by_episode(episode, 0.2, seed=5)
    assert torch.equal(torch.sort(torch.cat([train, val])).values, torch.arange(1000))
    train_ids, val_ids = set(episode[train].tolist()), set(episode[val].tolist())
    assert not train_ids & val_ids and len(val_ids) == 8 and len(train_ids) == 32
    again = split_by_episode(episode, 0.2, seed=5)
    assert torch.equal(again[1], val)
    other = split_by_episode(episode, 0.2, seed=6)
    assert set(episode[other[1]].tolist()) != val_ids
    with pytest.raises(ValueError, match="2 episodes"):
        split_by_episode(torch.zeros(10, dtype=torch.long), 0.2, seed=0)


def test_dataset_errors_name_the_folder_and_the_field(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        load_costmap_dataset(tmp_path / "nowhere")
    bad = TensorDict(
        {
            "costmap": torch.full((4, 1, 64, 64), 255, dtype=torch.uint8),  # ROS's -1 as uint8
            "episode": torch.zeros(4, dtype=torch.long),
        },
        batch_size=[4],
    )
    bad.memmap(tmp_path / "bad")
    with pytest.raises(ValueError, match=r"bad.*'costmap'.*255"):
        load_costmap_dataset(tmp_path / "bad")
    bad.exclude("episode").memmap(tmp_path / "no_episode")
    with pytest.raises(ValueError, match=r"no_episode.*'episode'"):
        load_costmap_dataset(tmp_path / "no_episode")
    bad["costmap"] = torch.zeros(4, 1, 60, 60, dtype=torch.uint8)  # not padded to the VAE's size
    bad.memmap(tmp_path / "small", existsok=True)
    with pytest.raises(ValueError, match=r"small.*'costmap'.*\[N, 1, 64, 64\]"):
        load_costmap_dataset(tmp_path / "small", size=64)


# ----------------------------------------------------------------------------- training


def test_training_beats_the_untrained_model_and_the_mean_map(dataset, tmp_path):
    cfg = vae_cfg(
        dataset,
        "frame_stride=1",
        "vae.latent_dim=8",
        f"vae.channels=[{','.join(map(str, TINY))}]",
        "max_epochs=8",
        "batch_size=8",
        "val_fraction=0.25",
        "num_preview=4",
        "device=cpu",
    )
    result = train_vae_script.train_vae(cfg, tmp_path)
    # The untrained decoder outputs ~0.5 everywhere; training must do much better than that
    # and than the best input-independent guess (the train-set mean map). Seen on this tiny
    # collection (16 episodes of 10 near-identical maps) with split seeds 0-3: MSE ratios
    # 0.26-0.45 to the untrained model and 0.75-0.91 to the mean map.
    assert result["val_mse_pixel"] < 0.6 * result["initial_val_mse_pixel"]
    assert result["val_mse_pixel"] < result["mean_map_val_mse_pixel"]
    assert result["val_recon"] < 0.6 * result["initial_val_recon"]

    data = load_dataset(dataset)
    split = json.loads((tmp_path / "split.json").read_text())
    assert not set(split["train_episodes"]) & set(split["val_episodes"])
    assert (
        sorted(split["train_episodes"] + split["val_episodes"]) == data["episode"].unique().tolist()
    )
    held_out = torch.isin(data["episode"], torch.tensor(split["val_episodes"]))
    assert result["n_val"] == int(held_out.sum()) and result["n_train"] == int((~held_out).sum())
    assert result["n_val_episodes"] == round(0.25 * data["episode"].unique().numel())

    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["epoch"]) for r in rows] == list(range(result["epochs_run"] + 1))
    best = rows[result["best_epoch"]]
    assert float(best["val_mse_pixel"]) == pytest.approx(result["val_mse_pixel"])
    assert min(float(r["val_loss"]) for r in rows[1:]) == pytest.approx(result["val_loss"])
    for name in ("loss_curves.png", "reconstructions.png"):
        assert (tmp_path / name).stat().st_size > 1000
    # the TorchRL logger (vae.logger=csv): the same val_loss per epoch, and the hyper-parameters
    logged = (tmp_path / "logs" / "vae" / "scalars" / "val_loss.csv").read_text().split()
    assert [(int(float(a)), float(b)) for a, b in (x.split(",") for x in logged)] == [
        (int(r["epoch"]), pytest.approx(float(r["val_loss"]))) for r in rows
    ]
    hparams = next((tmp_path / "logs" / "vae" / "texts").glob("hparams*")).read_text()
    assert "vae.latent_dim: 8" in hparams and "batch_size: 8" in hparams

    # The checkpoint is the best epoch's model: it reproduces the held-out error.
    ckpt = read_vae_checkpoint(tmp_path / "vae.pt")
    assert ckpt["epoch"] == result["best_epoch"]
    assert ckpt["val_episodes"] == split["val_episodes"]
    assert ckpt["train_config"]["vae"]["channels"] == list(TINY)
    vae = load_vae(tmp_path / "vae.pt")
    x = costmap_to_unit(data["costmap"][held_out])
    with torch.no_grad():
        mse = (vae.decode(vae.encode(x)[0]) - x).square().mean()
    assert float(mse) == pytest.approx(result["val_mse_pixel"], rel=1e-4)


def test_smoke_preset_runs_from_the_memory_map(dataset, tmp_path):
    cfg = vae_cfg(
        dataset,
        "smoke=true",
        f"vae.channels=[{','.join(map(str, SMALL))}]",
        "smoke_overrides.max_epochs=1",
        "preload=false",
    )
    result = train_vae_script.train_vae(cfg, tmp_path)
    episode = load_dataset(dataset)["episode"]
    first_8 = torch.isin(episode, episode.unique()[:8])  # smoke: max_episodes 8, every frame
    assert result["epochs_run"] == 1 and result["n_train"] + result["n_val"] == int(first_8.sum())
    assert load_vae(result["checkpoint"]).latent_dim == 32


# ----------------------------------------------------------------------------- checkpoints


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    vae = ConvVAE(latent_dim=8, channels=(4, 8, 8, 8))
    path = tmp_path / "vae.pt"
    save_vae(vae, path, extra={"epoch": 3})
    loaded = load_vae(path)
    x = torch.rand(2, 1, 64, 64)
    torch.testing.assert_close(loaded.encode(x), vae.encode(x))
    assert not loaded.training and not (tmp_path / "vae.pt.tmp").exists()

    assert_unreadable_checkpoints_fail(load_vae, path, tmp_path, keep_bytes=2000)
    no_weights = tmp_path / "no_weights.pt"
    torch.save({"config": vae.config()}, no_weights)
    with pytest.raises(ValueError, match=r"no_weights\.pt.*'state_dict'"):
        load_vae(no_weights)
    assert_rejects_checkpoint_config(load_vae, path, tmp_path, "latent_dim", 16)
    bad_config = tmp_path / "bad_config.pt"
    ckpt = torch.load(path, weights_only=True)
    ckpt["config"] = {"latent_dim": 8, "colour": "red"}
    torch.save(ckpt, bad_config)
    with pytest.raises(ValueError, match=r"bad_config\.pt.*'config'"):
        load_vae(bad_config)


def test_frame_stride_keeps_every_kth_step(dataset, tmp_path):
    from ptdrl.collectors.dataset import load_dataset

    cfg = vae_cfg(
        dataset,
        "frame_stride=4",
        "vae.latent_dim=8",
        f"vae.channels=[{','.join(map(str, TINY))}]",
        "max_epochs=1",
        "batch_size=8",
        "device=cpu",
    )
    result = train_vae_script.train_vae(cfg, tmp_path)
    steps = load_dataset(dataset)["step"]
    assert result["n_train"] + result["n_val"] == int((steps % 4 == 0).sum())


class _Killed(Exception):
    """Stands for a kill of the stage's process."""


def test_a_killed_run_goes_on_after_its_last_epoch_to_the_uninterrupted_result(
    dataset, tmp_path, monkeypatch
):
    """Killed in epoch 3's validation (after epoch 2 was saved), run again in the same folder:
    the same checkpoint weights, rows of metrics.csv (but their seconds) and result as a run
    never killed; the saved run is gone once the outputs are written."""
    from ptdrl.training.loop import RESUME

    cfg = vae_cfg(
        dataset,
        "frame_stride=4",
        "vae.latent_dim=8",
        f"vae.channels=[{','.join(map(str, TINY))}]",
        "max_epochs=4",
        "early_stopping.patience=10",
        "batch_size=16",
        "device=cpu",
    )
    whole = train_vae_script.train_vae(cfg, tmp_path / "whole")
    real, calls = train_vae_script.evaluate, []

    def dies_in_epoch_3(*args, **kwargs):  # calls: the untrained model's, then one per epoch
        calls.append(1)
        if len(calls) == 4:
            raise _Killed
        return real(*args, **kwargs)

    monkeypatch.setattr(train_vae_script, "evaluate", dies_in_epoch_3)
    with pytest.raises(_Killed):
        train_vae_script.train_vae(cfg, tmp_path / "killed")
    assert (tmp_path / "killed" / RESUME).is_file()
    monkeypatch.setattr(train_vae_script, "evaluate", real)
    with pytest.raises(ValueError, match="a killed run of another config"):
        train_vae_script.train_vae({**cfg, "lr": cfg["lr"] * 2}, tmp_path / "killed")
    resumed = train_vae_script.train_vae({**cfg, "num_threads": 3}, tmp_path / "killed")
    assert not (tmp_path / "killed" / RESUME).exists()
    a = read_vae_checkpoint(tmp_path / "whole" / "vae.pt")["state_dict"]
    b = read_vae_checkpoint(tmp_path / "killed" / "vae.pt")["state_dict"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    rows = []
    for run in ("whole", "killed"):
        with (tmp_path / run / "metrics.csv").open() as f:
            rows.append([{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)])
    assert rows[0] == rows[1] and len(rows[0]) == 5  # the untrained model's row, 4 epochs
    paths = ("checkpoint",)
    assert {k: v for k, v in whole.items() if k not in paths} == {
        k: v for k, v in resumed.items() if k not in paths
    }
