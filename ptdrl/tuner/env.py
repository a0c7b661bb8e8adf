"""The env the tuners (DDQN; the continuous TD3 baseline) act in: NavEnv + the frozen world model (``state = [z, h, v]``) +
``RewardSum`` (``episode_reward``), built from a resolved ``conf/nav.yaml`` mapping."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torchrl.envs import ActionScaling, Compose, ExcludeTransform, RewardSum, TransformedEnv

from ptdrl.config import bind
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.build import PoolMap
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.modules.mdnrnn import load_mdnrnn
from ptdrl.modules.vae import load_vae
from ptdrl.modules.world_model import STATES, WorldModelTransform
from ptdrl.params import ParamRanges
from ptdrl.tuner.decision import DecisionPeriod

log = logging.getLogger(__name__)


def load_world_model(
    vae_path: str | Path,
    mdnrnn_path: str | Path,
    device: str | torch.device = "cpu",
    compile_encoder: bool = False,
    encoder_bf16: bool = False,
    state: str = "zhv",
) -> WorldModelTransform:
    """The frozen world-model transform from the VAE and MDN-RNN checkpoints of stages 2 and 3
    (``compile_encoder``, ``encoder_bf16``, ``state``: see :class:`WorldModelTransform`). Errors name the
    file; a latent size that differs between the two is an error too."""
    vae = load_vae(vae_path, map_location=device)
    mdnrnn = load_mdnrnn(mdnrnn_path, map_location=device)
    if vae.latent_dim != mdnrnn.latent_dim:
        raise ValueError(
            f"{mdnrnn_path}: MDN-RNN latent_dim {mdnrnn.latent_dim} does not match the VAE's "
            f"{vae.latent_dim} ({vae_path})"
        )
    return WorldModelTransform(
        vae, mdnrnn, vae.latent_dim, mdnrnn.hidden, compile_encoder, encoder_bf16, state
    )


PRECISIONS = ("auto", "bf16", "fp32")


@dataclass(frozen=True)
class TunerConfig:
    """The ``tuner`` group (``conf/tuner/default.yaml``)."""

    encoder_precision: str  # PRECISIONS; auto: bf16 where the device has it natively
    state: str  # STATES: what the tuner's state holds (WorldModelTransform)
    decision_period: int  # control steps per decision (1: 10 Hz); ptdrl/tuner/decision.py

    def __post_init__(self) -> None:
        if self.decision_period < 1:
            raise ValueError(
                f"config 'tuner.decision_period' must be >= 1 step, got {self.decision_period}"
            )
        if self.state not in STATES:
            raise ValueError(
                f"config 'tuner.state': {self.state!r} is not one of {', '.join(STATES)}"
            )
        if self.encoder_precision not in PRECISIONS:
            raise ValueError(
                f"config 'tuner.encoder_precision': {self.encoder_precision!r} is not one of "
                f"{', '.join(PRECISIONS)}"
            )


def native_bf16(device: str | torch.device) -> bool:
    """Whether ``device`` computes bf16 natively: a CUDA GPU with bf16 support, or a CPU with
    AVX512-BF16 or AMX-BF16 (Linux ``/proc/cpuinfo`` flags; elsewhere: no). Without them
    oneDNN emulates bf16, several times slower than fp32 (an AVX2-only CPU: 408 against 63 ms
    per batch of 64 cost-maps, 1 thread)."""
    dev = torch.device(device)
    if dev.type == "cuda":
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported())
    if dev.type != "cpu":
        return False
    try:
        return cpuinfo_has_native_bf16(Path("/proc/cpuinfo").read_text())
    except OSError:
        return False


def cpuinfo_has_native_bf16(cpuinfo: str) -> bool:
    """Whether a ``/proc/cpuinfo`` text lists the AVX512-BF16 or AMX-BF16 flag."""
    flags = (
        line.split(":", 1)[-1].split() for line in cpuinfo.splitlines() if line.startswith("flags")
    )
    return any({"avx512_bf16", "amx_bf16"} & set(f) for f in flags)


def encoder_bf16(precision: str, device: str | torch.device) -> bool:
    """Whether the VAE encoder runs under bf16 autocast for ``tuner.encoder_precision``
    (``auto``: :func:`native_bf16`)."""
    if precision not in PRECISIONS:
        raise ValueError(
            f"config 'tuner.encoder_precision': {precision!r} is not one of {', '.join(PRECISIONS)}"
        )
    return native_bf16(device) if precision == "auto" else precision == "bf16"


def load_env_world_model(
    cfg: Mapping[str, Any],
    vae_path: str | Path,
    mdnrnn_path: str | Path,
    compile_encoder: bool = False,
    state: str | None = None,
) -> WorldModelTransform:
    """:func:`load_world_model` on the ``env.device``, in the precision of
    ``tuner.encoder_precision`` and with the state ``tuner.state`` of the resolved config (or
    ``state``: a trained policy's own), as training and evaluation both need it; the choice is
    logged."""
    device = cfg["env"]["device"]
    tuner = bind(TunerConfig, cfg["tuner"], "tuner")
    precision = tuner.encoder_precision
    bf16 = encoder_bf16(precision, device)
    log.info(
        "world-model encoder in %s on %s (tuner.encoder_precision=%s; native bf16: %s)",
        "bf16" if bf16 else "fp32",
        device,
        precision,
        native_bf16(device),
    )
    return load_world_model(
        vae_path, mdnrnn_path, device, compile_encoder, bf16, state or tuner.state
    )


def make_tuner_env(
    cfg: Mapping[str, Any],
    world_model: WorldModelTransform,
    batch_size: int | None = None,
    seed: int | None = None,
    occ_map: OccupancyMap | None = None,
    fields: GoalFields | None = None,
    drop_keys: tuple[str, ...] = (),
    param_ranges: ParamRanges | None = None,
    decision_period: int = 1,
    pool: Sequence[PoolMap] = (),
) -> TransformedEnv:
    """``NavEnv`` (batch ``[B]``) wrapped with ``world_model`` and ``RewardSum``. The transform
    object is shared between calls (its networks are frozen). ``drop_keys``: observations the
    caller does not need, removed after the world model has read them (e.g. ``costmap`` and
    ``scan`` in training: the collector then does not copy 1 MB per step of 64 envs).
    ``param_ranges``: the action is continuous parameters (NavEnv), normalised to ``[-1, 1]`` by
    TorchRL's ``ActionScaling`` (the continuous tuner's actions). ``decision_period`` > 1: one
    env step is that many NavEnv steps with the action held (training at a lower decision rate,
    :class:`~ptdrl.tuner.decision.DecisionPeriod`; evaluation holds the action instead).
    ``pool``: the maps of ``map.pool`` in turn (:func:`ptdrl.envs.factory.make_nav_env`)."""
    nav = make_nav_env(
        cfg,
        batch_size=batch_size,
        seed=seed,
        occ_map=occ_map,
        fields=fields,
        param_ranges=param_ranges,
        pool=pool,
    )
    device = nav.device
    transforms = [world_model.clone().to(device)]
    if decision_period > 1:  # after the world model (its memory follows every inner step), and
        transforms.append(DecisionPeriod(decision_period))  # before ActionScaling (see its doc)
    transforms.append(RewardSum())
    if param_ranges is not None:
        transforms.append(ActionScaling())
    if drop_keys:
        transforms.append(ExcludeTransform(*drop_keys))
    return TransformedEnv(nav, Compose(*transforms))
