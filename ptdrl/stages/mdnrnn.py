"""Stage mdnrnn: encode the dataset with the frozen VAE (cached as ``latents.pt``), then train the
MDN-RNN against a persistence baseline (:mod:`ptdrl.training.mdnrnn`; writes ``mdnrnn.pt``)."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptdrl.config import bind, require
from ptdrl.stages import artifact
from ptdrl.stages.collect import DATASET
from ptdrl.threads import use_threads
from ptdrl.training.loop import check_logger
from ptdrl.training.mdnrnn import (
    encode_dataset,
    latents_meta,
    load_latents,
    log_results,
    train_mdnrnn,
)
from ptdrl.training.vae import CHECKPOINT as VAE_CHECKPOINT

NAME = "mdnrnn"
log = logging.getLogger(__name__)
INPUTS = ("collect", "vae")
LATENTS = "latents.pt"


@dataclass(frozen=True)
class MDNRNNModelConfig:
    """``mdnrnn.mdnrnn``: the network (:class:`ptdrl.modules.mdnrnn.MDNRNN`)."""

    latent_dim: int | None  # must match the latents (None: take it from them)
    hidden: int  # LSTM units
    gaussians: int  # mixture components per latent dim
    residual: bool  # predict the means relative to z_t
    log_sigma_min: float  # soft bounds of the components' log std
    log_sigma_max: float


@dataclass(frozen=True)
class MDNRNNTrainConfig:
    """``mdnrnn.train``: Adam on windows of one episode, early stopping on validation NLL."""

    lr: float
    grad_clip: float
    batch_size: int  # windows per batch
    seq_len: int  # transitions per window
    max_steps: int  # gradient steps at most
    eval_every: int  # gradient steps between validation passes
    patience: int  # validation passes without improvement before stopping
    min_delta: float  # nats / latent dim
    val_fraction: float
    test_fraction: float

    def __post_init__(self) -> None:
        require(
            f"{NAME}.train",
            self,
            {
                "lr": (self.lr > 0 and math.isfinite(self.lr), "a finite number > 0"),
                "grad_clip": (self.grad_clip > 0, "> 0"),
                "batch_size": (self.batch_size >= 1, ">= 1 window"),
                "seq_len": (self.seq_len >= 1, ">= 1 transition"),
                "max_steps": (self.max_steps >= 1, ">= 1 gradient step"),
                "eval_every": (self.eval_every >= 1, ">= 1 gradient step"),
                "patience": (self.patience >= 1, ">= 1 validation pass"),
                "min_delta": (self.min_delta >= 0, ">= 0"),
            },
        )
        if not (0 < self.val_fraction and 0 < self.test_fraction) or (
            self.val_fraction + self.test_fraction >= 1
        ):
            raise ValueError(
                "config 'mdnrnn.train': val_fraction and test_fraction must be > 0 with a sum "
                f"< 1, got {self.val_fraction}, {self.test_fraction}"
            )


@dataclass(frozen=True)
class MDNRNNConfig:
    """The ``mdnrnn`` section (``conf/stage/mdnrnn.yaml``)."""

    action_keys: tuple[str, ...]  # observation keys of a_t (WorldModelTransform's)
    encode_batch: int  # cost-maps per VAE forward
    device: str  # auto | cpu | cuda[:i]
    num_threads: int  # torch intra-op threads (with follow_load: at most)
    follow_load: bool  # fewer threads while other processes keep cores busy (ptdrl/threads.py)
    logger: str  # TorchRL logger ("": none)
    seed: int
    mdnrnn: MDNRNNModelConfig
    train: MDNRNNTrainConfig


def check(cfg: Mapping[str, Any]) -> MDNRNNConfig:
    """The bound ``mdnrnn`` section (errors name the key), before anything runs."""
    bound = bind(MDNRNNConfig, cfg[NAME], NAME)
    require(NAME, bound, {"num_threads": (bound.num_threads >= 1, ">= 1")})
    check_logger(bound.logger, f"{NAME}.logger")
    return bound


def run(cfg: Mapping[str, Any], out_dir: str | Path, inputs: Mapping[str, Path]) -> dict:
    """Encode (or reuse ``out_dir/latents.pt``) and train; returns the test NLLs of the MDN-RNN and
    of the persistence baseline (scalars)."""
    c = cfg[NAME]
    bound = check(cfg)
    use_threads(bound.num_threads, bound.follow_load, NAME)
    progress = bool(cfg["progress"])
    cached = Path(out_dir) / LATENTS
    given = bool(inputs.get("collect") and inputs.get("vae"))
    if cached.is_file() and not given:  # a run folder's own latents, trained again
        latents = load_latents(cached)
    else:
        dataset, vae = artifact(inputs, "collect", DATASET), artifact(inputs, "vae", VAE_CHECKPOINT)
        wanted = {"dataset": str(dataset), "vae": str(vae), "action_keys": list(c["action_keys"])}
        # An earlier (killed) run of this folder encoded them already: reused if of these inputs.
        if cached.is_file() and latents_meta(cached) == wanted:
            latents = load_latents(cached)
        else:
            if cached.is_file():
                log.warning(f"[mdnrnn] {cached} encodes other inputs: encoding again")
            latents = encode_dataset(c, dataset, vae, cached, progress=progress)
    res = train_mdnrnn(c, latents, out_dir, progress=progress)
    log_results(res)
    return {k: v for k, v in res.items() if isinstance(v, int | float | str)}
