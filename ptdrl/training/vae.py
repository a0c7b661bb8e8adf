"""Stage 2: train the ConvVAE of the world model on collected cost-maps.

The stage (its inputs and the files it writes): :mod:`ptdrl.stages.vae`, run by
``experiments/vae.py`` and the pipeline; the functions here are plain (the tests call them).
"""

from __future__ import annotations

import contextlib
import copy
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tqdm import tqdm

from ptdrl import threads
from ptdrl.collectors.costmaps import load_costmap_dataset
from ptdrl.collectors.splits import split_by_episode
from ptdrl.config import bind
from ptdrl.io import atomic_write_json
from ptdrl.losses.vae_loss import VAELoss
from ptdrl.modules.vae import ConvVAE, costmap_to_unit, load_vae, save_vae
from ptdrl.training.loop import (
    RESUME,
    EarlyStopping,
    MetricsCSV,
    Resume,
    fit,
    random_state,
    restore_random_state,
    stage_logger,
    training_device,
)
from ptdrl.training.plots import plot_reconstructions, plot_vae_losses

log = logging.getLogger(__name__)

CHECKPOINT = "vae.pt"
METRICS = (
    "epoch",
    "lr",
    "train_loss",
    "train_recon",
    "train_kl",
    "train_kl_raw",
    "val_loss",
    "val_recon",
    "val_kl",
    "val_kl_raw",
    "val_mse_pixel",
    "val_mae_pixel",
    "seconds",
)


@dataclass(frozen=True)
class VAEModelConfig:
    """``vae.vae``: :class:`~ptdrl.modules.vae.ConvVAE`."""

    latent_dim: int
    channels: tuple[int, ...]


@dataclass(frozen=True)
class VAELossConfig:
    """``vae.loss``: :class:`~ptdrl.losses.vae_loss.VAELoss`."""

    reconstruction: str  # mse | bce
    kl_tolerance: float  # free bits: nats per latent dim
    kl_weight: float


@dataclass(frozen=True)
class EarlyStoppingConfig:
    patience: int  # epochs without a val loss below best - min_delta
    min_delta: float


@dataclass(frozen=True)
class PlateauConfig:
    """``vae.scheduler``: ReduceLROnPlateau on the val loss."""

    factor: float
    patience: int
    min_lr: float


@dataclass(frozen=True)
class VAEConfig:
    """The ``vae`` section (``conf/stage/vae.yaml``; bound by :func:`ptdrl.config.bind`)."""

    frame_stride: int  # train on every n-th control step
    num_threads: int  # torch intra-op threads (with follow_load: at most)
    follow_load: bool  # fewer threads while other processes keep cores busy (ptdrl/threads.py)
    max_episodes: int | None  # the first N episode ids only (None: all)
    val_fraction: float
    seed: int
    device: str  # auto | cpu | cuda[:i]
    vae: VAEModelConfig
    loss: VAELossConfig
    batch_size: int
    lr: float
    max_epochs: int
    early_stopping: EarlyStoppingConfig
    scheduler: PlateauConfig
    preload: bool
    num_preview: int
    smoke: bool
    smoke_overrides: dict
    logger: str  # TorchRL logger of the epochs' metrics (LOGGERS; "": none)

    def __post_init__(self) -> None:
        bad = [k for k in ("frame_stride", "batch_size", "max_epochs") if getattr(self, k) < 1]
        if bad or not self.lr > 0 or not 0 < self.val_fraction < 1:
            raise ValueError(
                f"config 'vae': need frame_stride, batch_size, max_epochs >= 1, lr > 0 and "
                f"0 < val_fraction < 1; got {self}"
            )


# Keys of train_vae's mapping beside the section's.
RUN_KEYS = ("data", "progress")


# ----------------------------------------------------------------------------- data


class _Maps:
    """The cost-maps of some rows, served as float ``[b, 1, H, W]`` batches on ``device``."""

    def __init__(
        self, costmap: torch.Tensor, rows: torch.Tensor, device: torch.device, preload: bool
    ):
        self.device, self.preload = device, preload
        self.rows = rows
        self.map_shape = tuple(costmap.shape[1:])  # (1, H, W)
        self.maps = costmap[rows].to(device) if preload else costmap

    def __len__(self) -> int:
        return self.rows.numel()

    def batch(self, positions: torch.Tensor) -> torch.Tensor:
        if self.preload:
            maps = self.maps[positions.to(self.device)]
        else:  # sorted reads from the memory map
            maps = self.maps[self.rows[positions].sort().values].to(self.device)
        return costmap_to_unit(maps)

    def batches(self, batch_size: int, generator: torch.Generator | None = None):
        order = (
            torch.randperm(len(self), generator=generator)
            if generator is not None
            else torch.arange(len(self))
        )
        for start in range(0, len(self), batch_size):
            yield self.batch(order[start : start + batch_size])


# ----------------------------------------------------------------------------- metrics


@contextlib.contextmanager
def _seeded_rng(device: torch.device, seed: int):
    """The global RNGs seeded with ``seed`` inside, restored on exit: every validation pass
    draws the same posterior samples, so successive epochs compare without sampling noise."""
    devices = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


def _totals(out: TensorDictBase) -> dict[str, torch.Tensor]:
    loss = sum(v for k, v in out.items() if k.startswith("loss_"))
    return {
        "loss": loss,
        "recon": out["loss_reconstruction"],
        "kl": out["loss_kl"],
        "kl_raw": out["kl"],
    }


@torch.no_grad()
def evaluate(
    vae: ConvVAE, loss_fn: VAELoss, maps: _Maps, batch_size: int, seed: int
) -> dict[str, float]:
    """Held-out metrics: the loss terms (batch means, as in training) and the per-pixel MSE and
    MAE on the 0-1 scale of the reconstruction from ``z = mu``."""
    vae.eval()
    sums: dict[str, torch.Tensor] = {}
    with _seeded_rng(maps.device, seed):
        for x in maps.batches(batch_size):
            b = x.shape[0]
            parts = _totals(loss_fn(TensorDict({"costmap": x}, batch_size=[b])))
            recon = vae.decode(vae.encode(x)[0])
            parts["mse_pixel"] = (recon - x).square().mean((1, 2, 3)).sum() / b
            parts["mae_pixel"] = (recon - x).abs().mean((1, 2, 3)).sum() / b
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v.detach() * b
    return {k: float(v) / len(maps) for k, v in sums.items()}


@torch.no_grad()
def mean_map_baseline(train: _Maps, val: _Maps, batch_size: int) -> dict[str, float]:
    """Per-pixel MSE and MAE on the held-out maps of the constant prediction "the train-set
    mean cost-map": what a VAE that ignores its input would reach."""
    total = torch.zeros(1, *train.map_shape, device=train.device)
    for x in train.batches(batch_size):
        total += x.sum(0, keepdim=True)
    mean = total / len(train)
    mse = mae = 0.0
    for x in val.batches(batch_size):
        mse += float((x - mean).square().mean((1, 2, 3)).sum())
        mae += float((x - mean).abs().mean((1, 2, 3)).sum())
    return {"mse_pixel": mse / len(val), "mae_pixel": mae / len(val)}


@torch.no_grad()
def preview(vae: ConvVAE, val: _Maps, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` held-out cost-maps and their reconstructions from ``z = mu``: the maps are evenly
    spread over the held-out rows that have some cost (over all rows if fewer than ``n`` do)."""
    n = max(1, min(n, len(val)))
    batch = 256
    occupied = torch.cat([x.flatten(1).amax(1).cpu() > 0 for x in val.batches(batch)])
    pool = (
        torch.nonzero(occupied).squeeze(1) if int(occupied.sum()) >= n else torch.arange(len(val))
    )
    positions = pool[torch.linspace(0, pool.numel() - 1, n).round().long()]
    x = val.batch(positions)
    return x, vae.decode(vae.encode(x)[0])


# ----------------------------------------------------------------------------- training


def _merge(base: dict, extra: Mapping) -> dict:
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def check_config(cfg: Mapping[str, Any]) -> VAEConfig:
    """The ``vae`` section bound (smoke overrides applied; ``data`` and ``progress`` aside)."""
    section = {k: v for k, v in cfg.items() if k not in RUN_KEYS}
    if section.get("smoke"):
        section = _merge(section, section.get("smoke_overrides") or {})
    return bind(VAEConfig, section, "vae")


def train_vae(cfg: Mapping[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Train a ConvVAE as ``conf/stage/vae.yaml`` describes, on the dataset folder ``data`` (a
    plain, resolved mapping), writing ``vae.pt``, ``metrics.csv``, ``loss_curves.png``,
    ``reconstructions.png`` and ``split.json`` into ``out_dir``. Returns the final metrics: the best
    epoch's held-out ``val_*`` values (``val_mse_pixel``, ``val_mae_pixel``: per-pixel error on
    the 0-1 scale from ``z = mu``), ``initial_val_*`` (the untrained model), ``mean_map_val_*``
    (the constant train-mean-map baseline), epochs, split sizes and the checkpoint path."""
    cfg = dict(cfg)
    if cfg.get("smoke"):
        cfg = _merge(cfg, cfg.get("smoke_overrides") or {})
    check_config(cfg)
    if not cfg.get("data"):
        raise ValueError("train_vae config: 'data' is required (a dataset folder)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seed, device = int(cfg["seed"]), training_device(str(cfg["device"]), "vae.device")
    batch_size, progress = int(cfg["batch_size"]), bool(cfg.get("progress", True))
    torch.manual_seed(seed)
    vae = ConvVAE(int(cfg["vae"]["latent_dim"]), tuple(cfg["vae"]["channels"])).to(device)

    data_path = Path(str(cfg["data"]))
    data = load_costmap_dataset(data_path, size=vae.in_size)
    costmap, episode = data.get("costmap"), data.get("episode").reshape(-1).long()
    rows = torch.arange(episode.numel())
    if cfg.get("max_episodes") is not None:
        keep = torch.unique(episode)[: int(cfg["max_episodes"])]
        rows = torch.nonzero(torch.isin(episode, keep)).squeeze(1)
    stride = int(cfg.get("frame_stride") or 1)
    if stride > 1 and "step" in data.keys():  # 10 Hz frames are near-duplicates: thin them out
        rows = rows[data.get("step").reshape(-1)[rows] % stride == 0]
    train_pos, val_pos = split_by_episode(episode[rows], float(cfg["val_fraction"]), seed)
    train_rows, val_rows = rows[train_pos], rows[val_pos]
    split = {
        "data": str(data_path),
        "train_episodes": torch.unique(episode[train_rows]).tolist(),
        "val_episodes": torch.unique(episode[val_rows]).tolist(),
    }
    atomic_write_json(out / "split.json", split)
    preload = bool(cfg.get("preload", True))
    train = _Maps(costmap, train_rows, device, preload)
    val = _Maps(costmap, val_rows, device, preload)

    lc = cfg["loss"]
    loss_fn = VAELoss(vae, lc["reconstruction"], float(lc["kl_tolerance"]), float(lc["kl_weight"]))
    optimizer = torch.optim.Adam(vae.parameters(), lr=float(cfg["lr"]))
    sc = cfg["scheduler"]
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimizer,
        mode="min",
        factor=float(sc["factor"]),
        patience=int(sc["patience"]),
        min_lr=float(sc["min_lr"]),
    )
    es = cfg["early_stopping"]
    baseline = mean_map_baseline(train, val, batch_size)
    shuffle = torch.Generator().manual_seed(seed)
    n_batches = math.ceil(len(train) / batch_size)

    def val_metrics() -> dict[str, float]:
        return {f"val_{k}": v for k, v in evaluate(vae, loss_fn, val, batch_size, seed).items()}

    def train_epoch(epoch: int) -> dict[str, float]:
        vae.train()
        sums: dict[str, torch.Tensor] = {}
        batches = tqdm(
            train.batches(batch_size, shuffle),
            total=n_batches,
            desc=f"epoch {epoch}",
            leave=False,
            disable=not progress,
        )
        for x in batches:
            threads.tick()
            b = x.shape[0]
            parts = _totals(loss_fn(TensorDict({"costmap": x}, batch_size=[b])))
            optimizer.zero_grad(set_to_none=True)
            parts["loss"].backward()
            optimizer.step()
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v.detach() * b
        lr = optimizer.param_groups[0]["lr"]  # this epoch's (the scheduler steps after it)
        return {"lr": lr} | {f"train_{k}": float(v) / len(train) for k, v in sums.items()}

    def val_epoch(epoch: int) -> dict[str, float]:
        m = val_metrics()
        scheduler.step(m["val_loss"])
        return m

    def save_best(row: dict) -> None:
        val_m = {k.removeprefix("val_"): v for k, v in row.items() if k.startswith("val_")}
        extra = {
            "train_config": cfg,
            "epoch": row["epoch"],
            "val_metrics": val_m,
            "val_episodes": split["val_episodes"],
            "data": str(data_path),
        }
        save_vae(vae, out / CHECKPOINT, extra=extra)

    def state() -> dict:
        return {
            "vae": vae.state_dict(),
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "shuffle": shuffle.get_state(),
            "random": random_state(device),
        }

    def load(saved: dict) -> None:
        vae.load_state_dict(saved["vae"])
        optimizer.load_state_dict(saved["optimizer"])
        scheduler.load_state_dict(saved["scheduler"])
        shuffle.set_state(saved["shuffle"])
        restore_random_state(saved["random"])

    resume = Resume(out / RESUME, state, load, cfg)  # (a killed stage goes on after its last epoch)
    run = fit(
        train_epoch,
        val_epoch,
        rounds=int(cfg["max_epochs"]),
        monitor="val_loss",
        stopper=EarlyStopping(int(es["patience"]), float(es["min_delta"])),
        log=MetricsCSV(
            out / "metrics.csv", METRICS, stage_logger(cfg["logger"], out, "vae", cfg), "epoch"
        ),
        on_best=save_best,
        initial=lambda: {"lr": float(cfg["lr"])} | val_metrics(),
        finite=("train_loss", "val_loss"),
        name="train_vae",
        postfix=lambda row, stopper: {
            "train": f"{row['train_loss']:.1f}",
            "val": f"{row['val_loss']:.1f}",
            "mse_px": f"{row['val_mse_pixel']:.4f}",
            "best": stopper.best_round,
        },
        progress=progress,
        resume=resume,
    )
    initial = {k: v for k, v in run.initial.items() if k.startswith("val_")}
    best_metrics = (
        {k: v for k, v in run.best_row.items() if k.startswith("val_")} if run.best_row else initial
    )

    best = load_vae(out / CHECKPOINT, map_location=device)
    plot_vae_losses(
        run.history, loss_fn.kl_floor * loss_fn.kl_weight, baseline, out / "loss_curves.png"
    )
    plot_reconstructions(
        *preview(best, val, int(cfg.get("num_preview", 8))), out / "reconstructions.png"
    )
    result = {
        "best_epoch": run.best_round,
        "epochs_run": run.rounds_run,
        "stopped_early": run.stopped_early,
        **best_metrics,
        **{f"initial_{k}": v for k, v in initial.items()},
        **{f"mean_map_val_{k}": v for k, v in baseline.items()},
        "n_train": len(train),
        "n_val": len(val),
        "n_train_episodes": len(split["train_episodes"]),
        "n_val_episodes": len(split["val_episodes"]),
        "checkpoint": str(out / CHECKPOINT),
        "data": str(data_path),
    }
    resume.path.unlink(missing_ok=True)  # (the outputs are written: nothing to go on from)
    log.info(
        f"held-out per-pixel reconstruction error (0-1 scale, z = mu, best epoch "
        f"{run.best_round}): MSE {result['val_mse_pixel']:.5f}, MAE {result['val_mae_pixel']:.5f} "
        f"({len(val)} maps from {result['n_val_episodes']} episodes); untrained: MSE "
        f"{result['initial_val_mse_pixel']:.5f}; train mean-map baseline: MSE "
        f"{baseline['mse_pixel']:.5f}, MAE {baseline['mae_pixel']:.5f}"
    )
    return result
