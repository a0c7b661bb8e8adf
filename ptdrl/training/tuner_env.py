"""The env the DDQN tuner acts in: NavEnv + the frozen world model (``state = [z, h, v]``) +
``RewardSum`` (``episode_reward``), built from a resolved ``conf/nav.yaml`` mapping."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torchrl.envs import Compose, ExcludeTransform, RewardSum, TransformedEnv

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.modules.mdnrnn import load_mdnrnn
from ptdrl.modules.vae import load_vae
from ptdrl.modules.world_model import WorldModelTransform


def load_world_model(
    vae_path: str | Path,
    mdnrnn_path: str | Path,
    device: str | torch.device = "cpu",
    compile_encoder: bool = False,
    encoder_bf16: bool = False,
) -> WorldModelTransform:
    """The frozen world-model transform from the VAE and MDN-RNN checkpoints of stages 2 and 3
    (``compile_encoder``, ``encoder_bf16``: see :class:`WorldModelTransform`). Errors name the
    file; a latent size that differs between the two is an error too."""
    vae = load_vae(vae_path, map_location=device)
    mdnrnn = load_mdnrnn(mdnrnn_path, map_location=device)
    if vae.latent_dim != mdnrnn.latent_dim:
        raise ValueError(
            f"{mdnrnn_path}: MDN-RNN latent_dim {mdnrnn.latent_dim} does not match the VAE's "
            f"{vae.latent_dim} ({vae_path})"
        )
    return WorldModelTransform(
        vae, mdnrnn, vae.latent_dim, mdnrnn.hidden, compile_encoder, encoder_bf16
    )


def load_env_world_model(
    cfg: Mapping[str, Any],
    vae_path: str | Path,
    mdnrnn_path: str | Path,
    compile_encoder: bool = False,
) -> WorldModelTransform:
    """:func:`load_world_model` on the device and in the precision (``world_model_bf16``) of the
    resolved config's ``env`` group, as training and evaluation both need it."""
    env_cfg = cfg["env"]
    return load_world_model(
        vae_path,
        mdnrnn_path,
        env_cfg["device"],
        compile_encoder,
        bool(env_cfg["world_model_bf16"]),
    )


def make_tuner_env(
    cfg: Mapping[str, Any],
    world_model: WorldModelTransform,
    batch_size: int | None = None,
    seed: int | None = None,
    occ_map: OccupancyMap | None = None,
    fields: GoalFields | None = None,
    drop_keys: tuple[str, ...] = (),
) -> TransformedEnv:
    """``NavEnv`` (batch ``[B]``) wrapped with ``world_model`` and ``RewardSum``. The transform
    object is shared between calls (its networks are frozen). ``drop_keys``: observations the
    caller does not need, removed after the world model has read them (e.g. ``costmap`` and
    ``scan`` in training: the collector then does not copy 1 MB per step of 64 envs)."""
    nav = make_nav_env(cfg, batch_size=batch_size, seed=seed, occ_map=occ_map, fields=fields)
    device = nav.device
    transforms = [world_model.clone().to(device), RewardSum()]
    if drop_keys:
        transforms.append(ExcludeTransform(*drop_keys))
    return TransformedEnv(nav, Compose(*transforms))
