"""MDN-RNN: the World Models memory of PTDRL (an LSTM with a mixture-density head).

Input at step ``t``: ``[z_t, a_t]`` with ``z_t`` the VAE latent ``[L]`` (``L = 32``) and
``a_t = [v, ω, inflation_radius]`` (``[3]``: the commanded ``cmd_vel`` in m/s and rad/s and the
inflation radius in m of the parameter set chosen at ``t``, see :func:`action_features`). Output:
for each of the ``L`` latent dims, a ``K``-component 1-D Gaussian mixture over ``z_{t+1}`` (the
World Models factorisation, ``K = 5``): ``p(z_{t+1} | h_{t+1}) = prod_d sum_k pi_dk N(mu_dk,
sigma_dk^2)``.

Deviation from the reference (a config switch): with ``residual=True`` (default) the head
predicts ``mu - z_t``, so an untrained model starts from persistence rather than from zero;
the cost-map moves little in 0.1 s.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ptdrl.modules.checkpoint import build_model, read_checkpoint, save_model

LSTMState = tuple[torch.Tensor, torch.Tensor]


def action_features(cmd_vel: torch.Tensor, inflation_radius: torch.Tensor) -> torch.Tensor:
    """``a_t = [v, ω, inflation_radius]`` ``[..., 3]`` from ``cmd_vel`` ``[..., 2]`` (m/s, rad/s)
    and ``inflation_radius`` ``[..., 1]`` (m): what the MDN-RNN reads beside ``z_t``."""
    return torch.cat([cmd_vel, inflation_radius], dim=-1).float()


class MDNRNN(nn.Module):
    """LSTM over ``[z_t, a_t]`` with a per-latent-dim Gaussian-mixture head over ``z_{t+1}``.

    Args:
        latent_dim: ``L``, the VAE latent size (32).
        action_dim: size of ``a_t`` (3: ``v, ω, inflation_radius``).
        hidden: LSTM hidden units ``H`` (256); ``h`` is part of the DDQN state.
        gaussians: mixture components ``K`` per latent dim (5).
        residual: predict the mixture means relative to ``z_t`` (see the module docstring).
        log_sigma_min, log_sigma_max: bounds of ``log_sigma`` (a soft clamp, keeps the NLL finite).

    The LSTM state ``(h, c)`` is batch first: two tensors ``[B, H]`` (``None``: zeros).
    """

    def __init__(
        self,
        latent_dim: int = 32,
        action_dim: int = 3,
        hidden: int = 256,
        gaussians: int = 5,
        residual: bool = True,
        log_sigma_min: float = -7.0,
        log_sigma_max: float = 2.0,
    ) -> None:
        super().__init__()
        if min(latent_dim, action_dim, hidden, gaussians) < 1:
            raise ValueError("latent_dim, action_dim, hidden and gaussians must be >= 1")
        if not log_sigma_min < log_sigma_max:
            raise ValueError("need log_sigma_min < log_sigma_max")
        self.latent_dim, self.action_dim = latent_dim, action_dim
        self.hidden, self.gaussians = hidden, gaussians
        self.residual = residual
        self.log_sigma_min, self.log_sigma_max = log_sigma_min, log_sigma_max
        self.lstm = nn.LSTM(latent_dim + action_dim, hidden, batch_first=True)
        self.head = nn.Linear(hidden, 3 * latent_dim * gaussians)

    def config(self) -> dict:
        """Constructor arguments (stored with checkpoints)."""
        return {
            "latent_dim": self.latent_dim,
            "action_dim": self.action_dim,
            "hidden": self.hidden,
            "gaussians": self.gaussians,
            "residual": self.residual,
            "log_sigma_min": self.log_sigma_min,
            "log_sigma_max": self.log_sigma_max,
        }

    def initial_state(self, batch: int, device: torch.device | str | None = None) -> LSTMState:
        """Zero ``(h, c)``, each ``[batch, H]``."""
        zeros = torch.zeros(batch, self.hidden, device=device)
        return zeros, zeros.clone()

    def _mixture(
        self, out: torch.Tensor, z: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Head on LSTM outputs ``[..., H]`` -> ``pi_logits, mu, log_sigma``, each ``[..., L, K]``."""
        raw = self.head(out).unflatten(-1, (3, self.latent_dim, self.gaussians))
        logits, mu, raw_sigma = raw.unbind(-3)
        if self.residual:
            mu = mu + z.unsqueeze(-1)
        lo, hi = self.log_sigma_min, self.log_sigma_max
        # Soft clamp to [lo, hi]: smooth, keeps gradients at the bounds.
        log_sigma = lo + (hi - lo) * torch.sigmoid(raw_sigma)
        return torch.log_softmax(logits, dim=-1), mu, log_sigma

    def forward(
        self, z: torch.Tensor, a: torch.Tensor, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, LSTMState]:
        """Run over sequences.

        Args:
            z: latents ``[B, T, L]``.
            a: action features ``[B, T, A]``.
            state: ``(h, c)`` each ``[B, H]`` before step 0, or ``None`` (zeros).

        Returns:
            ``pi_logits`` ``[B, T, L, K]`` (log-softmaxed over ``K``), ``mu`` ``[B, T, L, K]``,
            ``log_sigma`` ``[B, T, L, K]`` (the mixture over ``z_{t+1}`` for every ``t``) and the
            final ``(h, c)`` each ``[B, H]``.
        """
        if z.ndim != 3 or a.shape[:-1] != z.shape[:-1]:
            raise ValueError(
                f"need z [B, T, L] and a [B, T, A], got {tuple(z.shape)}, {tuple(a.shape)}"
            )
        x = torch.cat([z, a.to(z.dtype)], dim=-1)
        lstm_state = None if state is None else (state[0].unsqueeze(0), state[1].unsqueeze(0))
        out, (h, c) = self.lstm(x, lstm_state)
        pi_logits, mu, log_sigma = self._mixture(out, z)
        return pi_logits, mu, log_sigma, (h.squeeze(0), c.squeeze(0))

    def step(
        self, z: torch.Tensor, a: torch.Tensor, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, LSTMState]:
        """One step for a batch (the RL state transform's call).

        Args:
            z: ``z_t`` ``[B, L]``; a: ``a_t`` ``[B, A]``; state: ``(h_t, c_t)`` each ``[B, H]``
            or ``None`` (zeros).

        Returns:
            ``pi_logits, mu, log_sigma`` each ``[B, L, K]`` (the mixture over ``z_{t+1}``) and
            ``(h_{t+1}, c_{t+1})`` each ``[B, H]``.
        """
        pi_logits, mu, log_sigma, new_state = self.forward(z[:, None], a[:, None], state)
        return pi_logits[:, 0], mu[:, 0], log_sigma[:, 0], new_state


def save_mdnrnn(model: MDNRNN, path: str | Path, extra: dict | None = None) -> None:
    """Write ``{"config", "state_dict", **extra}`` to ``path`` atomically."""
    save_model(model, path, extra)


def load_mdnrnn(path: str | Path, map_location: str | torch.device = "cpu") -> MDNRNN:
    """An :class:`MDNRNN` from a checkpoint of :func:`save_mdnrnn` (eval mode). A missing or
    corrupt file raises an error that names it."""
    return build_model(MDNRNN, read_checkpoint(path, "MDN-RNN", map_location), path, "MDN-RNN")
