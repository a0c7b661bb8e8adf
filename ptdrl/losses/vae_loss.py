"""The ConvVAE loss of World Models: reconstruction + KL to ``N(0, I)`` with free bits."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from ptdrl.modules.vae import ConvVAE

RECONSTRUCTIONS = ("mse", "bce")


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """``KL(N(mu, exp(logvar)) || N(0, I))`` per sample ``[...]`` (nats, summed over the last
    dim ``L``): ``-0.5 * sum(1 + logvar - mu^2 - exp(logvar))``."""
    return -0.5 * (1.0 + logvar - mu.square() - logvar.exp()).sum(-1)


class VAELoss(LossModule):
    """TorchRL loss of the :class:`~ptdrl.modules.vae.ConvVAE` (World Models' objective).

    Reads ``"costmap"`` (see ``set_keys(costmap=...)``): float ``[B, 1, 64, 64]`` in ``[0, 1]``.
    Writes (TorchRL convention: the training objective is the sum of every ``loss_*`` entry,
    here ``loss_reconstruction + loss_kl``):

    * ``loss_reconstruction``: per-pixel error summed over the 64 x 64 pixels, averaged over the
      batch; squared error (``"mse"``, World Models) or binary cross-entropy (``"bce"``);
    * ``loss_kl``: ``kl_weight * mean_b max(KL_b, kl_tolerance * L)``, with ``KL_b`` the KL of
      sample ``b``'s posterior to ``N(0, I)`` (:func:`gaussian_kl`) and ``L`` the latent size:
      World Models' free bits (``kl_tolerance`` nats per latent dim are not penalised);
    * ``kl`` (detached, not part of the objective): ``mean_b KL_b`` before the free-bits clamp.

    The posterior is sampled (reparameterisation), so the loss is stochastic.
    """

    @dataclass
    class _AcceptedKeys:
        costmap: NestedKey = "costmap"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys: ClassVar[list[str]] = ["loss_reconstruction", "loss_kl", "kl"]

    def __init__(
        self,
        vae: ConvVAE,
        reconstruction: str = "mse",
        kl_tolerance: float = 0.5,
        kl_weight: float = 1.0,
    ) -> None:
        super().__init__()
        if reconstruction not in RECONSTRUCTIONS:
            raise ValueError(
                f"VAELoss: reconstruction must be one of {RECONSTRUCTIONS}, got {reconstruction!r}"
            )
        if kl_tolerance < 0 or kl_weight < 0:
            raise ValueError(
                f"VAELoss: kl_tolerance and kl_weight must be >= 0, got {kl_tolerance}, {kl_weight}"
            )
        self.vae = vae
        self.reconstruction = reconstruction
        self.kl_tolerance, self.kl_weight = float(kl_tolerance), float(kl_weight)

    @property
    def in_keys(self) -> list[NestedKey]:
        return [self.tensor_keys.costmap]

    @property
    def functional(self) -> bool:
        return False

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """TorchRL ``LossModule`` hook for value-estimator keys: this loss has no value estimator."""
        return None

    @property
    def kl_floor(self) -> float:
        """Free bits per sample (nats): ``kl_tolerance * latent_dim``."""
        return self.kl_tolerance * self.vae.latent_dim

    def pixel_error(self, recon: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Per-pixel reconstruction error ``[B, 1, 64, 64]`` (squared error or BCE)."""
        if self.reconstruction == "bce":
            return F.binary_cross_entropy(recon, target, reduction="none")
        return (recon - target).square()

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        x = tensordict.get(self.tensor_keys.costmap)
        recon, mu, logvar, _ = self.vae(x)
        recon_loss = self.pixel_error(recon, x).flatten(1).sum(-1).mean()
        kl = gaussian_kl(mu, logvar)
        kl_loss = self.kl_weight * kl.clamp_min(self.kl_floor).mean()
        return TensorDict(
            {
                "loss_reconstruction": recon_loss,
                "loss_kl": kl_loss,
                "kl": kl.mean().detach(),
            },
            batch_size=[],
        )
