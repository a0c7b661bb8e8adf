"""Stage 3: train the MDN-RNN on VAE latents of a collected dataset, against a persistence baseline.

The stage (its inputs and the files it writes): :mod:`ptdrl.stages.mdnrnn`, run by
``experiments/mdnrnn.py`` and the pipeline; the functions here are plain (the tests call them).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tqdm import tqdm

from ptdrl import threads
from ptdrl.collectors.costmaps import load_costmap_dataset
from ptdrl.collectors.sequences import WindowSampler, episode_chunks, split_windows
from ptdrl.collectors.splits import split_episodes
from ptdrl.io import atomic_torch_save, atomic_write_json
from ptdrl.losses.mdnrnn_loss import (
    MDNRNNLoss,
    fit_persistence_variance,
    gmm_nll,
    persistence_nll,
)
from ptdrl.modules.mdnrnn import MDNRNN, load_mdnrnn, save_mdnrnn
from ptdrl.modules.vae import costmap_to_unit, load_vae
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
from ptdrl.training.plots import plot_mdnrnn_losses

log = logging.getLogger(__name__)

LATENT_KEYS = ("z", "action_feat", "episode", "step")
CHECKPOINT = "mdnrnn.pt"
METRICS = ("step", "train_nll", "val_nll", "val_persistence_nll", "best_val_nll", "elapsed_s")


# --- data --------------------------------------------------------------------------------------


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
    atomic_torch_save({**{k: latents.get(k) for k in LATENT_KEYS}, "meta": meta or {}}, path)


def latents_meta(path: str | Path) -> dict:
    """The ``meta`` that :func:`save_latents` stored ({} if none, or unreadable)."""
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # (a damaged cache: the caller encodes again)
        return {}
    return dict(blob.get("meta") or {}) if isinstance(blob, dict) else {}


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

    ``cfg``: the ``conf/stage/mdnrnn.yaml`` dict (uses ``seed``, ``device``, ``mdnrnn``,
    ``train``). Writes the checkpoint, ``metrics.csv``, ``loss_curve.png`` and
    ``results.json`` in ``out_dir``; returns the results (NLL in nats per latent dim).
    """
    _check_latents(latents)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tc, mc = cfg["train"], dict(cfg["mdnrnn"])
    seed, device = int(cfg["seed"]), training_device(cfg["device"], "mdnrnn.device")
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
    ckpt = out / CHECKPOINT
    bar = tqdm(total=max_steps, desc="mdnrnn", unit="step", disable=not progress)

    steps_done = [0]  # gradient steps so far (a resumed run's bar starts there)

    def train_round(r: int) -> dict[str, float]:
        """Gradient steps up to the ``r``-th validation pass (every ``eval_every``, and the
        last step); the running mean of their NLL per latent dim."""
        last = min(r * eval_every, max_steps)
        running = 0.0
        for _ in range((r - 1) * eval_every + 1, last + 1):
            threads.tick()
            batch = split_windows(sampler.sample())
            loss = loss_fn(batch)["loss_nll"]
            optim.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), float(tc["grad_clip"]))
            optim.step()
            running += float(loss.detach()) / latent_dim
            bar.update(1)
        steps_done[0] = last
        return {"step": last, "train_nll": running / (last - (r - 1) * eval_every)}

    def val_round(r: int) -> dict[str, float]:
        val = float(evaluate_nll(model, held["val"])[0].mean())
        return {"val_nll": val, "val_persistence_nll": val_persistence}

    def save_best(row: dict) -> None:
        save_mdnrnn(model, ckpt, {"step": row["step"], "val_nll_per_dim": row["val_nll"]})

    def state() -> dict:
        return {
            "model": model.state_dict(),
            "optimizer": optim.state_dict(),
            "sampler": sampler.generator.get_state(),
            "steps": steps_done[0],
            "random": random_state(device),
        }

    def load(saved: dict) -> None:
        model.load_state_dict(saved["model"])
        optim.load_state_dict(saved["optimizer"])
        sampler.generator.set_state(saved["sampler"])
        restore_random_state(saved["random"])
        bar.update(saved["steps"])
        steps_done[0] = saved["steps"]

    resume = Resume(out / RESUME, state, load, cfg)  # (a killed stage goes on after its last round)
    run = fit(
        train_round,
        val_round,
        rounds=math.ceil(max_steps / eval_every),
        monitor="val_nll",
        stopper=EarlyStopping(int(tc["patience"]), float(tc["min_delta"])),
        log=MetricsCSV(
            out / "metrics.csv",
            METRICS,
            stage_logger(cfg.get("logger"), out, "mdnrnn", cfg),
            "step",
        ),
        on_best=save_best,
        finite=("train_nll", "val_nll"),
        name="train_mdnrnn",
        round_key=None,
        time_key="elapsed_s",
        best_key="best_val_nll",
        postfix=lambda row, stopper: {
            "train": f"{row['train_nll']:.3f}",
            "val": f"{row['val_nll']:.3f}",
            "best": f"{stopper.best:.3f}",
        },
        bar=bar,
        resume=resume,
    )

    best_model = load_mdnrnn(ckpt, map_location=device)
    test_mdn, n_test = evaluate_nll(best_model, held["test"])
    test_pers = persistence_eval(held["test"], var)
    results = {
        "test_nll_mdnrnn": float(test_mdn.mean()),
        "test_nll_persistence": float(test_pers.mean()),
        "test_nll_mdnrnn_per_dim": test_mdn.tolist(),
        "test_nll_persistence_per_dim": test_pers.tolist(),
        "persistence_var": var.cpu().tolist(),
        "best_step": run.best_row["step"] if run.best_row else 0,
        "best_val_nll": run.best,
        "val_nll_persistence": val_persistence,
        "steps": run.history[-1]["step"],
        "episodes": {k: int(v.numel()) for k, v in split.items()},
        "test_transitions": n_test,
        "train_windows": len(sampler),
        "checkpoint": str(ckpt),
        "units": "nats per latent dim (mean over dims of the per-dim NLL)",
    }
    atomic_write_json(out / "results.json", results, indent=1)
    plot_mdnrnn_losses(run.history, out / "loss_curve.png")
    resume.path.unlink(missing_ok=True)  # (the outputs are written: nothing to go on from)
    return results


def log_results(results: dict) -> None:
    """The held-out NLL per latent dim of the MDN-RNN and of the persistence baseline."""
    mdn, pers = results["test_nll_mdnrnn_per_dim"], results["test_nll_persistence_per_dim"]
    lines = [
        f"held-out NLL per latent dim [nats], {results['test_transitions']} transitions of "
        f"{results['episodes']['test']} test episodes:",
        " dim   mdnrnn  persistence",
        *(f"{d:4d} {a:8.3f} {b:12.3f}" for d, (a, b) in enumerate(zip(mdn, pers, strict=True))),
        f"mean {results['test_nll_mdnrnn']:8.3f} {results['test_nll_persistence']:12.3f}",
    ]
    log.info("\n".join(lines))


def encode_dataset(
    cfg: dict,
    dataset: str | Path,
    vae_path: str | Path,
    latents_path: str | Path,
    progress: bool = True,
) -> TensorDict:
    """Encode a collected dataset with a VAE checkpoint (``cfg``: ``action_keys``,
    ``encode_batch``, ``device``) and cache the latents at ``latents_path``."""
    vae = load_vae(vae_path)
    rows = load_costmap_dataset(dataset, size=vae.in_size)
    latents = encode_latents(
        rows,
        vae,
        list(cfg["action_keys"]),
        int(cfg["encode_batch"]),
        training_device(cfg["device"], "mdnrnn.device"),
        progress=progress,
    )
    meta = {"dataset": str(dataset), "vae": str(vae_path), "action_keys": list(cfg["action_keys"])}
    save_latents(latents, latents_path, meta)
    return latents
