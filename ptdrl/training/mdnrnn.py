"""Stage 3: train the MDN-RNN on VAE latents of a collected dataset, against a persistence baseline.

The entry point, its options and the files it writes: ``experiments/train_mdnrnn.py``; the
functions here run the same without Hydra (the pipeline and the tests call them).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path

import matplotlib
import torch
from tensordict import TensorDict, TensorDictBase
from tqdm import tqdm

from ptdrl.collectors.sequences import WindowSampler, episode_chunks, split_windows
from ptdrl.losses.mdnrnn_loss import (
    MDNRNNLoss,
    fit_persistence_variance,
    gmm_nll,
    persistence_nll,
)
from ptdrl.modules.mdnrnn import MDNRNN, load_mdnrnn, save_mdnrnn

matplotlib.use("Agg")
import matplotlib.pyplot as plt

LATENT_KEYS = ("z", "action_feat", "episode", "step")
CHECKPOINT = "mdnrnn.pt"


# --- data --------------------------------------------------------------------------------------


def load_rows(path: str | Path) -> TensorDictBase:
    """A collected dataset ``[N]``: the collector's folder (``meta.json`` + ``data/``) or a bare
    memory-mapped TensorDict folder."""
    path = Path(path)
    if (path / "data").is_dir():
        from ptdrl.collectors.dataset import load_dataset

        return load_dataset(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no dataset folder")
    return TensorDict.load_memmap(path)


@torch.no_grad()
def encode_latents(
    rows: TensorDictBase,
    vae: torch.nn.Module,
    action_keys: list[str],
    batch: int = 512,
    device: torch.device | str = "cpu",
    progress: bool = True,
) -> TensorDict:
    """Latents ``[N]``: ``z`` ``[N, L]`` (VAE mean of ``costmap / 100``), ``action_feat``
    (the ``action_keys`` concatenated, float), ``episode``, ``step`` — in the rows' order."""
    from ptdrl.modules.vae import costmap_to_unit  # uint8 0-100 -> float 0-1

    for key in ("costmap", "episode", "step", *action_keys):
        if key not in rows.keys():
            raise KeyError(f"dataset has no field '{key}' (has {sorted(rows.keys())})")
    vae = vae.to(device).eval()
    n = rows.shape[0]
    chunks = []
    for lo in tqdm(range(0, n, batch), desc="encoding", unit="batch", disable=not progress):
        costmap = costmap_to_unit(rows.get("costmap")[lo : lo + batch].to(device))
        chunks.append(vae.encode(costmap)[0].float().cpu())
    feats = [rows.get(k).float().reshape(n, -1) for k in action_keys]
    return TensorDict(
        {
            "z": torch.cat(chunks),
            "action_feat": torch.cat(feats, -1),
            "episode": rows.get("episode").reshape(n).long().clone(),
            "step": rows.get("step").reshape(n).long().clone(),
        },
        batch_size=[n],
    )


def save_latents(latents: TensorDictBase, path: str | Path, meta: dict | None = None) -> None:
    """``latents.pt``: a dict of the latent tensors (+ ``meta``), written atomically."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({**{k: latents.get(k) for k in LATENT_KEYS}, "meta": meta or {}}, tmp)
    os.replace(tmp, path)


def load_latents(path: str | Path) -> TensorDict:
    """The latents of :func:`save_latents` (error naming the file and the missing field)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no latents file")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    for key in LATENT_KEYS:
        if not isinstance(blob, dict) or key not in blob:
            raise ValueError(f"{path}: latents file lacks the field '{key}'")
    n = blob["z"].shape[0]
    return TensorDict({k: blob[k] for k in LATENT_KEYS}, batch_size=[n])


def split_episodes(
    episode: torch.Tensor, val_fraction: float, test_fraction: float, seed: int
) -> dict[str, torch.Tensor]:
    """Disjoint sets of episode ids ``{"train", "val", "test"}`` (a seeded shuffle; val and test
    get at least one episode each)."""
    ids = torch.unique(episode)
    n = ids.numel()
    if n < 3:
        raise ValueError(f"need at least 3 episodes to split train/val/test, got {n}")
    perm = ids[torch.randperm(n, generator=torch.Generator().manual_seed(seed))]
    n_test = max(1, round(test_fraction * n))
    n_val = max(1, round(val_fraction * n))
    if n_test + n_val >= n:
        raise ValueError(f"val_fraction + test_fraction leave no training episode ({n} in all)")
    return {
        "test": perm[:n_test],
        "val": perm[n_test : n_test + n_val],
        "train": perm[n_test + n_val :],
    }


# --- evaluation -------------------------------------------------------------------------------


@torch.no_grad()
def evaluate_nll(
    model: MDNRNN, transitions: TensorDict, batch: int = 256
) -> tuple[torch.Tensor, int]:
    """Mean NLL per latent dim ``[L]`` over the masked transitions of ``transitions``
    ``[M, T]`` (windows from a zero LSTM state), and the number of transitions."""
    was_training = model.training
    model.eval()
    total = torch.zeros(transitions.get("z").shape[-1], dtype=torch.float64)
    count = 0
    for lo in range(0, transitions.shape[0], batch):
        td = transitions[lo : lo + batch]
        pi, mu, log_sigma, _ = model(td.get("z"), td.get("action_feat"))
        nll = gmm_nll(td.get("z_next"), pi, mu, log_sigma, sum_dims=False)
        mask = td.get("mask")
        total += nll[mask].double().sum(0).cpu()
        count += int(mask.sum())
    model.train(was_training)
    return (total / max(count, 1)).float(), count


def persistence_eval(transitions: TensorDict, var: torch.Tensor) -> torch.Tensor:
    """Mean persistence-baseline NLL per latent dim ``[L]`` over the masked transitions."""
    mask = transitions.get("mask")
    nll = persistence_nll(transitions.get("z")[mask], transitions.get("z_next")[mask], var)
    return nll.double().mean(0).float().cpu()


# --- training ---------------------------------------------------------------------------------


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _check_latents(latents: TensorDictBase) -> None:
    for key in LATENT_KEYS:
        if key not in latents.keys():
            raise KeyError(f"latents lack the field '{key}' (need {list(LATENT_KEYS)})")
    if latents.get("z").ndim != 2 or latents.get("action_feat").ndim != 2:
        raise ValueError("latents need z [N, L] and action_feat [N, A]")


def train_mdnrnn(
    cfg: dict, latents: TensorDictBase, out_dir: str | Path, progress: bool = True
) -> dict:
    """Train an MDN-RNN on ``latents`` ``[N]`` (``z``, ``action_feat``, ``episode``, ``step``;
    any row order) and compare it with the persistence baseline on held-out episodes.

    ``cfg``: the ``conf/train_mdnrnn.yaml`` dict (uses ``seed``, ``device``, ``mdnrnn``,
    ``train``). Writes the checkpoint, ``metrics.csv``, ``loss_curve.png`` and
    ``results.json`` in ``out_dir``; returns the results (NLL in nats per latent dim).
    """
    _check_latents(latents)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tc, mc = cfg["train"], dict(cfg["mdnrnn"])
    seed, device = int(cfg["seed"]), _device(cfg["device"])
    torch.manual_seed(seed)
    seq_len = int(tc["seq_len"])
    latents = latents.to_tensordict().to("cpu")
    latent_dim = latents.get("z").shape[-1]
    action_dim = latents.get("action_feat").shape[-1]
    if mc.get("latent_dim") not in (None, latent_dim):
        raise ValueError(f"mdnrnn.latent_dim={mc['latent_dim']} but the latents have {latent_dim}")
    mc["latent_dim"], mc["action_dim"] = latent_dim, action_dim

    split = split_episodes(
        latents.get("episode"), float(tc["val_fraction"]), float(tc["test_fraction"]), seed
    )
    parts = {k: latents[torch.isin(latents.get("episode"), ids)] for k, ids in split.items()}
    sampler = WindowSampler(parts["train"], seq_len, int(tc["batch_size"]), seed, device)
    held = {k: split_windows(episode_chunks(parts[k], seq_len)).to(device) for k in ("val", "test")}
    train_all = split_windows(episode_chunks(parts["train"], seq_len))
    for name, tr in (("train", train_all), *held.items()):
        if not bool(tr.get("mask").any()):
            raise ValueError(f"the {name} split has no transition (episodes of a single step)")
    model = MDNRNN(**mc).to(device)
    min_var = math.exp(2 * model.log_sigma_min)  # the model's own floor on sigma
    var = fit_persistence_variance(
        train_all.get("z"), train_all.get("z_next"), train_all.get("mask"), min_var
    ).to(device)
    val_persistence = float(persistence_eval(held["val"], var).mean())

    loss_fn = MDNRNNLoss(model)
    optim = torch.optim.Adam(model.parameters(), lr=float(tc["lr"]))
    max_steps, eval_every = int(tc["max_steps"]), int(tc["eval_every"])
    patience, min_delta = int(tc["patience"]), float(tc["min_delta"])
    ckpt = out / CHECKPOINT
    rows: list[dict] = []
    best, best_step, bad, running, n_running = math.inf, 0, 0, 0.0, 0
    start = time.time()
    bar = tqdm(range(1, max_steps + 1), desc="mdnrnn", unit="step", disable=not progress)
    for it in bar:
        batch = split_windows(sampler.sample())
        loss = loss_fn(batch)["loss_nll"]
        optim.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), float(tc["grad_clip"]))
        optim.step()
        running += float(loss.detach()) / latent_dim
        n_running += 1
        if it % eval_every and it != max_steps:
            continue
        val = float(evaluate_nll(model, held["val"])[0].mean())
        improved = val < best - min_delta
        if improved:
            best, best_step, bad = val, it, 0
            save_mdnrnn(model, ckpt, {"step": it, "val_nll_per_dim": val})
        else:
            bad += 1
        rows.append(
            {
                "step": it,
                "train_nll": running / n_running,
                "val_nll": val,
                "val_persistence_nll": val_persistence,
                "best_val_nll": best,
                "elapsed_s": time.time() - start,
            }
        )
        running, n_running = 0.0, 0
        bar.set_postfix(train=f"{rows[-1]['train_nll']:.3f}", val=f"{val:.3f}", best=f"{best:.3f}")
        _write_metrics(out / "metrics.csv", rows)
        if bad >= patience:
            break
    bar.close()

    best_model = load_mdnrnn(ckpt, map_location=device)
    test_mdn, n_test = evaluate_nll(best_model, held["test"])
    test_pers = persistence_eval(held["test"], var)
    results = {
        "test_nll_mdnrnn": float(test_mdn.mean()),
        "test_nll_persistence": float(test_pers.mean()),
        "test_nll_mdnrnn_per_dim": test_mdn.tolist(),
        "test_nll_persistence_per_dim": test_pers.tolist(),
        "persistence_var": var.cpu().tolist(),
        "best_step": best_step,
        "best_val_nll": best,
        "val_nll_persistence": val_persistence,
        "steps": rows[-1]["step"],
        "episodes": {k: int(v.numel()) for k, v in split.items()},
        "test_transitions": n_test,
        "train_windows": len(sampler),
        "checkpoint": str(ckpt),
        "units": "nats per latent dim (mean over dims of the per-dim NLL)",
    }
    tmp = out / "results.json.tmp"
    tmp.write_text(json.dumps(results, indent=1))
    os.replace(tmp, out / "results.json")
    _plot(out / "loss_curve.png", rows)
    return results


def _write_metrics(path: Path, rows: list[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)


def _plot(path: Path, rows: list[dict]) -> None:
    steps = [r["step"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, [r["train_nll"] for r in rows], label="train (running mean)")
    ax.plot(steps, [r["val_nll"] for r in rows], label="validation")
    ax.axhline(rows[0]["val_persistence_nll"], color="k", ls="--", label="persistence (val)")
    ax.set_xlabel("gradient step")
    ax.set_ylabel("NLL [nats / latent dim]")
    ax.set_title("MDN-RNN")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def print_results(results: dict) -> None:
    """The held-out NLL per latent dim of the MDN-RNN and of the persistence baseline."""
    mdn, pers = results["test_nll_mdnrnn_per_dim"], results["test_nll_persistence_per_dim"]
    print(
        f"held-out NLL per latent dim [nats], {results['test_transitions']} transitions of "
        f"{results['episodes']['test']} test episodes:"
    )
    print(" dim   mdnrnn  persistence")
    for d, (a, b) in enumerate(zip(mdn, pers, strict=True)):
        print(f"{d:4d} {a:8.3f} {b:12.3f}")
    print(f"mean {results['test_nll_mdnrnn']:8.3f} {results['test_nll_persistence']:12.3f}")


def encode_dataset(
    cfg: dict,
    dataset: str | Path,
    vae_path: str | Path,
    latents_path: str | Path,
    progress: bool = True,
) -> TensorDict:
    """Encode a collected dataset with a VAE checkpoint (``cfg``: ``action_keys``,
    ``encode_batch``, ``device``) and cache the latents at ``latents_path``."""
    from ptdrl.modules.vae import load_vae

    rows = load_rows(dataset)
    vae = load_vae(vae_path)
    latents = encode_latents(
        rows,
        vae,
        list(cfg["action_keys"]),
        int(cfg["encode_batch"]),
        _device(cfg["device"]),
        progress=progress,
    )
    meta = {"dataset": str(dataset), "vae": str(vae_path), "action_keys": list(cfg["action_keys"])}
    save_latents(latents, latents_path, meta)
    return latents
