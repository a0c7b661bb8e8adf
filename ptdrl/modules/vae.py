"""ConvVAE: the World Models vision model of PTDRL (cost-map 64 x 64 -> latent ``z``).

Architecture of the reference code (Ha & Schmidhuber's ``ConvVAE``):

* encoder: 4 conv layers, kernel 4, stride 2, ReLU, ``32-64-128-256`` channels
  (64 -> 31 -> 14 -> 6 -> 2 cells), flattened ``2 x 2 x 256 = 1024``; linear heads to ``mu``
  and ``logvar`` ``[L]`` (``L = latent_dim = 32``);
* decoder: linear ``L -> 1024`` seen as a ``[1024, 1, 1]`` image, 4 transposed convs with
  stride 2 and kernels 5, 5, 6, 6 (``128-64-32-1`` channels; 1 -> 5 -> 13 -> 30 -> 64 cells),
  ReLU between, a sigmoid at the end.

Input: the cost-map as a float ``[B, 1, 64, 64]`` in ``[0, 1]``: ROS's OccupancyGrid 0-100
(uint8, unknown as 0: NavEnv's ``costmap`` observation and the collected datasets) divided by 100
by :func:`costmap_to_unit`, the one place that changes the cost-map's unit; output: its
reconstruction, same shape and range.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from ptdrl.modules.checkpoint import build_model, read_checkpoint, save_model

COSTMAP_SCALE = 100.0  # ROS OccupancyGrid cost of a lethal cell: the VAE sees costmap / 100
_DECODER_KERNELS = (5, 5, 6, 6)
_CONV_KERNEL, _STRIDE = 4, 2


def costmap_to_unit(costmap: torch.Tensor) -> torch.Tensor:
    """The VAE input from a cost-map in ROS's OccupancyGrid unit: uint8 0-100 (NavEnv's
    ``costmap`` observation, the collected datasets, a robot's cost-map) -> float32
    ``costmap / 100`` in [0, 1]. Floating-point input is taken to be on the 0-1 scale already
    (e.g. a bare float dataset) and only cast to float32."""
    if costmap.dtype == torch.uint8:
        return costmap.float() / COSTMAP_SCALE
    return costmap.float()


class ConvVAE(nn.Module):
    """Convolutional VAE over single-channel ``in_size x in_size`` cost-maps.

    Args:
        latent_dim: ``L``, size of ``z`` (32 as in the reference code; the paper's text says 64).
        channels: encoder channels of the 4 conv layers; the decoder mirrors the first three
            (``channels[2], channels[1], channels[0], 1``).
        in_size: side of the input map in cells; the World Models decoder produces 64 x 64, so
            only 64 is accepted (the parameter makes the assumption explicit).
    """

    def __init__(
        self,
        latent_dim: int = 32,
        channels: Sequence[int] = (32, 64, 128, 256),
        in_size: int = 64,
    ) -> None:
        super().__init__()
        channels = tuple(int(c) for c in channels)
        if latent_dim < 1:
            raise ValueError(f"ConvVAE: latent_dim must be >= 1, got {latent_dim}")
        if len(channels) != 4 or min(channels) < 1:
            raise ValueError(f"ConvVAE: channels must be 4 positive ints, got {channels}")
        if in_size != 64:
            raise ValueError(
                f"ConvVAE: in_size must be 64 (the World Models decoder outputs 64 x 64), got {in_size}"
            )
        self.latent_dim, self.channels, self.in_size = int(latent_dim), channels, int(in_size)

        layers: list[nn.Module] = []
        size, prev = in_size, 1
        for c in channels:
            layers += [nn.Conv2d(prev, c, _CONV_KERNEL, stride=_STRIDE), nn.ReLU()]
            size, prev = (size - _CONV_KERNEL) // _STRIDE + 1, c
        self.encoder = nn.Sequential(*layers, nn.Flatten())
        # Channels-last convolutions: on CPU (oneDNN) the encoder runs ~1.5x faster, same values
        # to float rounding; it encodes 64 maps in every tuner step.
        self.encoder.to(memory_format=torch.channels_last)
        self.flat_dim = prev * size * size  # 2 * 2 * 256 = 1024
        self.fc_mu = nn.Linear(self.flat_dim, latent_dim)
        self.fc_logvar = nn.Linear(self.flat_dim, latent_dim)

        self.fc_decode = nn.Linear(latent_dim, self.flat_dim)
        dec_channels = (self.flat_dim, channels[2], channels[1], channels[0], 1)
        layers = []
        for i, k in enumerate(_DECODER_KERNELS):
            layers.append(nn.ConvTranspose2d(dec_channels[i], dec_channels[i + 1], k, _STRIDE))
            layers.append(nn.ReLU() if i < len(_DECODER_KERNELS) - 1 else nn.Sigmoid())
        self.decoder = nn.Sequential(*layers)

    def config(self) -> dict:
        """Constructor arguments (stored with checkpoints)."""
        return {
            "latent_dim": self.latent_dim,
            "channels": list(self.channels),
            "in_size": self.in_size,
        }

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``x [B, 1, 64, 64]`` float in [0, 1] -> ``(mu, logvar)``, each ``[B, L]``."""
        if x.dim() != 4 or tuple(x.shape[1:]) != (1, self.in_size, self.in_size):
            raise ValueError(
                f"ConvVAE.encode: expected a cost-map batch [B, 1, {self.in_size}, {self.in_size}], "
                f"got {list(x.shape)}"
            )
        h = self.encoder(x.contiguous(memory_format=torch.channels_last))
        return self.fc_mu(h), self.fc_logvar(h)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """``z [B, L]`` -> reconstructed cost-map ``[B, 1, 64, 64]`` in (0, 1)."""
        h = self.fc_decode(z)
        return self.decoder(h.reshape(-1, self.flat_dim, 1, 1))

    def forward(
        self, x: torch.Tensor, sample: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """``x [B, 1, 64, 64]`` -> ``(recon [B, 1, 64, 64], mu [B, L], logvar [B, L], z [B, L])``,
        ``z = mu + exp(logvar / 2) * eps`` (reparameterised; ``sample=False``: ``z = mu``)."""
        mu, logvar = self.encode(x)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu) if sample else mu
        return self.decode(z), mu, logvar, z


def save_vae(model: ConvVAE, path: str | Path, extra: dict | None = None) -> None:
    """Write ``{"config", "state_dict", **extra}`` to ``path`` atomically; ``extra`` must hold only
    plain Python values and tensors (the checkpoint is read back with ``weights_only=True``)."""
    save_model(model, path, extra)


def read_vae_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """The checkpoint dict written by :func:`save_vae` (errors name the file and the field)."""
    return read_checkpoint(path, "VAE", map_location)


def load_vae(path: str | Path, map_location: str | torch.device = "cpu") -> ConvVAE:
    """A :class:`ConvVAE` from a checkpoint of :func:`save_vae`, in eval mode. A missing or
    corrupt file, or weights that do not fit the stored config, raise an error naming the file
    (and the field)."""
    return build_model(ConvVAE, read_vae_checkpoint(path, map_location), path, "VAE").to(
        map_location
    )
