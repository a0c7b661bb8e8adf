"""The MDN-RNN loss: negative log-likelihood of ``z_{t+1}`` under the per-dim Gaussian mixtures."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from ptdrl.modules.mdnrnn import MDNRNN

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def gmm_nll(
    z_next: torch.Tensor,
    pi_logits: torch.Tensor,
    mu: torch.Tensor,
    log_sigma: torch.Tensor,
    sum_dims: bool = True,
) -> torch.Tensor:
    """``-log p(z_next)`` under independent 1-D Gaussian mixtures, one per latent dim, in nats.

    Args:
        z_next: targets ``[..., L]``.
        pi_logits: mixture logits ``[..., L, K]`` (normalised here with ``log_softmax``, so raw
            or already log-softmaxed logits both work).
        mu, log_sigma: component means and log standard deviations ``[..., L, K]``.
        sum_dims: sum over the ``L`` latent dims (``[...]``) or keep them (``[..., L]``).

    Stable for tiny ``sigma`` and large ``|z|``: the mixture sum is a ``logsumexp`` of
    log-weights plus component log-densities, never a sum of densities.
    """
    log_pi = torch.log_softmax(pi_logits, dim=-1)
    scaled = (z_next.unsqueeze(-1) - mu) * torch.exp(-log_sigma)
    log_normal = -0.5 * scaled.square() - log_sigma - _LOG_SQRT_2PI
    nll = -torch.logsumexp(log_pi + log_normal, dim=-1)
    return nll.sum(-1) if sum_dims else nll


class MDNRNNLoss(LossModule):
    """TorchRL loss for the MDN-RNN (teacher forcing over windows from a zero LSTM state).

    Reads (default keys, see ``set_keys``): ``"z"`` ``[B, T, L]``, ``"action_feat"``
    ``[B, T, A]``, ``"z_next"`` ``[B, T, L]`` and, if present, ``"mask"`` ``[B, T]`` bool (the
    transitions that count). Writes ``loss_nll``: the NLL summed over latent dims, averaged over
    the counted ``(b, t)``, and ``nll_per_dim`` (the same divided by ``L``, detached).
    """

    @dataclass
    class _AcceptedKeys:
        z: NestedKey = "z"
        action: NestedKey = "action_feat"
        z_next: NestedKey = "z_next"
        mask: NestedKey = "mask"

    tensor_keys: _AcceptedKeys

    def __init__(self, mdnrnn: MDNRNN) -> None:
        super().__init__()
        self.mdnrnn = mdnrnn

    @property
    def functional(self) -> bool:
        return False

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """TorchRL ``LossModule`` hook for value-estimator keys: this loss has no value estimator."""
        return None

    def per_transition(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """NLL per latent dim ``[B, T, L]`` and the mask ``[B, T]`` (all ``True`` if absent)."""
        keys = self.tensor_keys
        z = tensordict.get(keys.z)
        pi_logits, mu, log_sigma, _ = self.mdnrnn(z, tensordict.get(keys.action))
        nll = gmm_nll(tensordict.get(keys.z_next), pi_logits, mu, log_sigma, sum_dims=False)
        mask = tensordict.get(keys.mask, None)
        if mask is None:
            mask = torch.ones(nll.shape[:-1], dtype=torch.bool, device=nll.device)
        return nll, mask.reshape(nll.shape[:-1]).bool()

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        nll, mask = self.per_transition(tensordict)
        total = torch.where(mask, nll.sum(-1), 0.0).sum()
        loss = total / mask.sum().clamp_min(1)
        return TensorDict(
            {"loss_nll": loss, "nll_per_dim": loss.detach() / nll.shape[-1]}, batch_size=[]
        )


def fit_persistence_variance(
    z: torch.Tensor, z_next: torch.Tensor, mask: torch.Tensor | None = None, min_var: float = 0.0
) -> torch.Tensor:
    """Closed-form (maximum-likelihood) ``sigma^2`` ``[L]`` of the persistence baseline
    ``z_{t+1} ~ N(z_t, diag(sigma^2))``: the mean of ``(z_{t+1} - z_t)^2`` per latent dim over
    the transitions ``[..., L]`` selected by ``mask`` ``[...]``, floored at ``min_var``."""
    sq = (z_next - z).double().square().reshape(-1, z.shape[-1])
    if mask is not None:
        sq = sq[mask.reshape(-1).bool()]
    if sq.shape[0] == 0:
        raise ValueError("no transitions to fit the persistence baseline on")
    return sq.mean(0).clamp_min(min_var).to(z.dtype)


def persistence_nll(z: torch.Tensor, z_next: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """NLL per latent dim ``[..., L]`` (nats) of ``z_next`` under ``N(z, diag(var))``."""
    return 0.5 * (z_next - z).square() / var + 0.5 * torch.log(var) + _LOG_SQRT_2PI
