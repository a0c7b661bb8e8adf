"""Stage 2: train the ConvVAE of the world model on collected cost-maps.

The entry point, its options and the files it writes: ``experiments/train_vae.py``; the
functions here run the same without Hydra (the pipeline and the tests call them).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib
import torch
from tensordict import TensorDict, TensorDictBase
from tqdm import tqdm

from ptdrl.collectors.dataset import DATA, META, load_dataset
from ptdrl.collectors.synthetic import make_synthetic_costmap_dataset
from ptdrl.losses.vae_loss import VAELoss
from ptdrl.modules.vae import COSTMAP_SCALE, ConvVAE, costmap_to_unit, load_vae, save_vae

matplotlib.use("Agg")
import matplotlib.pyplot as plt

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
REQUIRED = (
    "data",
    "val_fraction",
    "seed",
    "device",
    "vae",
    "loss",
    "batch_size",
    "lr",
    "max_epochs",
    "early_stopping",
    "scheduler",
)


# ----------------------------------------------------------------------------- data


def load_costmap_dataset(path: str | Path) -> TensorDictBase:
    """The dataset at ``path`` (``[N]``, memory-mapped), checked for what the VAE reads:
    ``costmap`` ``[N, 1, 64, 64]`` (uint8 0-100, or float 0-1) and ``episode`` ``[N]``.

    ``path`` is a collector folder (``meta.json`` + ``data/``, see
    :mod:`ptdrl.collectors.dataset`) or a bare memory-mapped TensorDict. Errors name the path
    and the field."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(
            f"{path}: no dataset folder (run experiments/collect.py, or pass data=synthetic)"
        )
    try:
        if (path / META).is_file() and (path / DATA).is_dir():
            data = load_dataset(path)
        else:
            data = TensorDict.load_memmap(path)
    except Exception as err:
        raise ValueError(f"{path}: not a readable memory-mapped dataset ({err})") from err
    for key in ("costmap", "episode"):
        if key not in data.keys():
            raise ValueError(
                f"{path}: the dataset has no field '{key}' (has {sorted(data.keys())})"
            )
    costmap, episode = data.get("costmap"), data.get("episode")
    if costmap.dim() != 4 or tuple(costmap.shape[1:]) != (1, 64, 64):
        raise ValueError(
            f"{path}: field 'costmap' must be [N, 1, 64, 64], got {list(costmap.shape)}"
        )
    if episode.shape != costmap.shape[:1] or episode.dtype.is_floating_point:
        raise ValueError(
            f"{path}: field 'episode' must be integer [N], got {episode.dtype} {list(episode.shape)}"
        )
    if costmap.shape[0] == 0:
        raise ValueError(f"{path}: the dataset has no rows")
    if costmap.dtype == torch.uint8:
        top = int(costmap.max())
        if top > COSTMAP_SCALE:
            raise ValueError(
                f"{path}: field 'costmap' has values up to {top}; expected ROS's 0-100 "
                "(unknown cells, -1, must be mapped to a cost before saving)"
            )
    elif costmap.dtype.is_floating_point:
        lo, hi = float(costmap.min()), float(costmap.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(f"{path}: float field 'costmap' must lie in [0, 1], got [{lo}, {hi}]")
    else:
        raise ValueError(
            f"{path}: field 'costmap' must be uint8 (0-100) or float, got {costmap.dtype}"
        )
    return data


def split_by_episode(
    episode: torch.Tensor, val_fraction: float, seed: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Row indices ``(train, val)`` (ascending) holding out ``round(val_fraction * E)`` of the
    ``E`` episode ids (at least one, at most ``E - 1``), drawn with ``seed``: every episode is
    entirely in one of the two sets."""
    if not 0.0 < val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in (0, 1), got {val_fraction}")
    episode = episode.reshape(-1).long()
    ids = torch.unique(episode)
    if ids.numel() < 2:
        raise ValueError(f"need at least 2 episodes to hold some out, got {ids.numel()}")
    n_val = min(max(1, round(val_fraction * ids.numel())), ids.numel() - 1)
    perm = torch.randperm(ids.numel(), generator=torch.Generator().manual_seed(seed))
    is_val = torch.isin(episode, ids[perm[:n_val]])
    return torch.nonzero(~is_val).squeeze(1), torch.nonzero(is_val).squeeze(1)


class _Maps:
    """The cost-maps of some rows, served as float ``[b, 1, 64, 64]`` batches on ``device``."""

    def __init__(
        self, costmap: torch.Tensor, rows: torch.Tensor, device: torch.device, preload: bool
    ):
        self.device, self.preload = device, preload
        self.rows = rows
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


# ----------------------------------------------------------------------------- training


def _merge(base: dict, extra: Mapping) -> dict:
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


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
    total = torch.zeros(1, 1, 64, 64, device=train.device)
    for x in train.batches(batch_size):
        total += x.sum(0, keepdim=True)
    mean = total / len(train)
    mse = mae = 0.0
    for x in val.batches(batch_size):
        mse += float((x - mean).square().mean((1, 2, 3)).sum())
        mae += float((x - mean).abs().mean((1, 2, 3)).sum())
    return {"mse_pixel": mse / len(val), "mae_pixel": mae / len(val)}


def _check_config(cfg: Mapping[str, Any]) -> None:
    missing = [k for k in REQUIRED if k not in cfg]
    if missing:
        raise KeyError(f"train_vae config: missing keys {missing}")
    if cfg["data"] in (None, "???", ""):
        raise ValueError("train_vae config: 'data' is required (a dataset folder or 'synthetic')")
    for key in ("batch_size", "max_epochs"):
        if int(cfg[key]) < 1:
            raise ValueError(f"train_vae config: '{key}' must be >= 1, got {cfg[key]}")
    if float(cfg["lr"]) <= 0:
        raise ValueError(f"train_vae config: 'lr' must be > 0, got {cfg['lr']}")


def _dataset_path(cfg: Mapping[str, Any], out_dir: Path) -> Path:
    if str(cfg["data"]) != "synthetic":
        return Path(str(cfg["data"]))
    path = out_dir / "synthetic_data"
    if not (path / META).is_file():
        s = cfg.get("synthetic") or {}
        make_synthetic_costmap_dataset(
            path,
            n_episodes=int(s.get("n_episodes", 64)),
            steps_per_episode=int(s.get("steps_per_episode", 50)),
            seed=int(s.get("seed", 0)),
        )
    return path


def train_vae(cfg: Mapping[str, Any], out_dir: str | Path) -> dict[str, Any]:
    """Train a ConvVAE as ``conf/train_vae.yaml`` describes (a plain, resolved mapping; see the
    module docstring for what it writes into ``out_dir``). Returns the final metrics: the best
    epoch's held-out ``val_*`` values (``val_mse_pixel``, ``val_mae_pixel``: per-pixel error on
    the 0-1 scale from ``z = mu``), ``initial_val_*`` (the untrained model), ``mean_map_val_*``
    (the constant train-mean-map baseline), epochs, split sizes and the checkpoint path."""
    cfg = dict(cfg)
    if cfg.get("smoke"):
        cfg = _merge(cfg, cfg.get("smoke_overrides") or {})
    _check_config(cfg)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seed, device = int(cfg["seed"]), _device(str(cfg["device"]))
    batch_size, progress = int(cfg["batch_size"]), bool(cfg.get("progress", True))
    torch.manual_seed(seed)

    data_path = _dataset_path(cfg, out)
    data = load_costmap_dataset(data_path)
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
    (out / "split.json").write_text(json.dumps(split))
    preload = bool(cfg.get("preload", True))
    train = _Maps(costmap, train_rows, device, preload)
    val = _Maps(costmap, val_rows, device, preload)

    vae = ConvVAE(int(cfg["vae"]["latent_dim"]), tuple(cfg["vae"]["channels"])).to(device)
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
    patience, min_delta = int(es["patience"]), float(es["min_delta"])
    baseline = mean_map_baseline(train, val, batch_size)

    csv_file = (out / "metrics.csv").open("w", newline="")
    writer = csv.DictWriter(csv_file, fieldnames=list(METRICS))
    writer.writeheader()
    history: list[dict] = []

    def record(row: dict) -> None:
        history.append(row)
        writer.writerow({k: row.get(k, "") for k in METRICS})
        csv_file.flush()

    start = time.perf_counter()
    initial = evaluate(vae, loss_fn, val, batch_size, seed)
    record(
        {"epoch": 0, "lr": float(cfg["lr"]), "seconds": 0.0}
        | {f"val_{k}": v for k, v in initial.items()}
    )
    shuffle = torch.Generator().manual_seed(seed)
    best_loss, best_epoch, best_metrics, bad_epochs = math.inf, 0, initial, 0
    n_batches = math.ceil(len(train) / batch_size)
    epochs = tqdm(range(1, int(cfg["max_epochs"]) + 1), desc="epochs", disable=not progress)
    try:
        for epoch in epochs:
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
                b = x.shape[0]
                parts = _totals(loss_fn(TensorDict({"costmap": x}, batch_size=[b])))
                optimizer.zero_grad(set_to_none=True)
                parts["loss"].backward()
                optimizer.step()
                for k, v in parts.items():
                    sums[k] = sums.get(k, 0.0) + v.detach() * b
            train_m = {k: float(v) / len(train) for k, v in sums.items()}
            if not math.isfinite(train_m["loss"]):
                raise FloatingPointError(f"train_vae: non-finite training loss in epoch {epoch}")
            val_m = evaluate(vae, loss_fn, val, batch_size, seed)
            if not math.isfinite(val_m["loss"]):
                raise FloatingPointError(f"train_vae: non-finite validation loss in epoch {epoch}")
            lr = optimizer.param_groups[0]["lr"]
            scheduler.step(val_m["loss"])
            record(
                {"epoch": epoch, "lr": lr, "seconds": time.perf_counter() - start}
                | {f"train_{k}": v for k, v in train_m.items()}
                | {f"val_{k}": v for k, v in val_m.items()}
            )
            if val_m["loss"] < best_loss - min_delta:
                best_loss, best_epoch, best_metrics, bad_epochs = val_m["loss"], epoch, val_m, 0
                save_vae(
                    vae,
                    out / CHECKPOINT,
                    extra={
                        "train_config": cfg,
                        "epoch": epoch,
                        "val_metrics": val_m,
                        "val_episodes": split["val_episodes"],
                        "data": str(data_path),
                    },
                )
            else:
                bad_epochs += 1
            epochs.set_postfix(
                train=f"{train_m['loss']:.1f}",
                val=f"{val_m['loss']:.1f}",
                mse_px=f"{val_m['mse_pixel']:.4f}",
                best=best_epoch,
                refresh=False,
            )
            if bad_epochs >= patience:
                break
    finally:
        csv_file.close()
        epochs.close()

    best = load_vae(out / CHECKPOINT, map_location=device)
    plot_losses(history, loss_fn.kl_floor * loss_fn.kl_weight, baseline, out / "loss_curves.png")
    plot_reconstructions(best, val, int(cfg.get("num_preview", 8)), out / "reconstructions.png")
    result = {
        "best_epoch": best_epoch,
        "epochs_run": history[-1]["epoch"],
        "stopped_early": history[-1]["epoch"] < int(cfg["max_epochs"]),
        **{f"val_{k}": v for k, v in best_metrics.items()},
        **{f"initial_val_{k}": v for k, v in initial.items()},
        **{f"mean_map_val_{k}": v for k, v in baseline.items()},
        "n_train": len(train),
        "n_val": len(val),
        "n_train_episodes": len(split["train_episodes"]),
        "n_val_episodes": len(split["val_episodes"]),
        "checkpoint": str(out / CHECKPOINT),
        "data": str(data_path),
    }
    print(
        f"held-out per-pixel reconstruction error (0-1 scale, z = mu, best epoch {best_epoch}): "
        f"MSE {result['val_mse_pixel']:.5f}, MAE {result['val_mae_pixel']:.5f} "
        f"({len(val)} maps from {result['n_val_episodes']} episodes); untrained: MSE "
        f"{result['initial_val_mse_pixel']:.5f}; train mean-map baseline: MSE "
        f"{baseline['mse_pixel']:.5f}, MAE {baseline['mae_pixel']:.5f}"
    )
    return result


# ----------------------------------------------------------------------------- figures


def plot_losses(history: list[dict], kl_floor: float, baseline: dict, path: Path) -> None:
    """Train / val objective, reconstruction, KL (with the free-bits floor) and the val
    per-pixel errors (with the mean-map baseline) per epoch."""
    epochs = [r["epoch"] for r in history]

    def series(key: str) -> tuple[list, list]:
        pts = [(r["epoch"], r[key]) for r in history if key in r]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    panels = (("loss", "objective (recon + KL)"), ("recon", "reconstruction (sum over pixels)"))
    for ax, (key, title) in zip(axes[0], panels, strict=True):
        for split in ("train", "val"):
            ax.plot(*series(f"{split}_{key}"), marker=".", label=split)
        ax.set_title(title, fontsize=10)
    ax = axes[1, 0]
    for split in ("train", "val"):
        ax.plot(*series(f"{split}_kl_raw"), marker=".", label=f"{split} KL")
    ax.axhline(kl_floor, color="gray", ls="--", label="free bits")
    ax.set_title("KL to N(0, I) per map (nats)", fontsize=10)
    ax = axes[1, 1]
    for key in ("mse", "mae"):
        (line,) = ax.plot(*series(f"val_{key}_pixel"), marker=".", label=f"val {key.upper()}")
        ax.axhline(
            baseline[f"{key}_pixel"], color=line.get_color(), ls=":", label=f"mean map {key}"
        )
    ax.set_yscale("log")
    ax.set_title("held-out per-pixel error (0-1 scale, z = mu)", fontsize=10)
    for ax in axes.flat:
        ax.set_xlabel("epoch")
        ax.set_xlim(min(epochs) - 0.2, max(epochs) + 0.2)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@torch.no_grad()
def plot_reconstructions(vae: ConvVAE, val: _Maps, n: int, path: Path) -> None:
    """``n`` held-out cost-maps (top) above their reconstructions from ``z = mu`` (bottom);
    black = lethal (1.0), white = free. The maps are evenly spread over the held-out rows that
    have some cost (over all rows if fewer than ``n`` do)."""
    n = max(1, min(n, len(val)))
    batch = 256
    occupied = torch.cat([x.flatten(1).amax(1).cpu() > 0 for x in val.batches(batch)])
    pool = (
        torch.nonzero(occupied).squeeze(1) if int(occupied.sum()) >= n else torch.arange(len(val))
    )
    positions = pool[torch.linspace(0, pool.numel() - 1, n).round().long()]
    x = val.batch(positions)
    recon = vae.decode(vae.encode(x)[0])
    mse = (recon - x).square().mean((1, 2, 3))
    fig, axes = plt.subplots(2, n, figsize=(1.6 * n, 3.6), squeeze=False)
    for j in range(n):
        for i, (img, label) in enumerate(((x, "held-out"), (recon, "VAE"))):
            ax = axes[i, j]
            ax.imshow(img[j, 0].cpu().numpy(), cmap="gray_r", vmin=0.0, vmax=1.0, origin="lower")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(label)
        axes[1, j].set_xlabel(f"MSE {float(mse[j]):.4f}", fontsize=8)
    fig.suptitle("held-out cost-maps (top) and reconstructions (bottom)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
