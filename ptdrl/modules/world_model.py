"""The World-Models state of PTDRL as a TorchRL ``Transform``: ``state = [z, h, v]``.

At every step of the wrapped NavEnv:

* ``z_t`` = the VAE's mean encoding of the cost-map observation (uint8 0-100, ``costmap_to_unit``);
* ``h_t`` (and the LSTM cell ``c_t``) = the MDN-RNN memory after reading ``[z_{t-1}, a_{t-1}]``,
  ``a = [cmd_vel (v, ω), inflation_radius]`` of the previous step (the paper's ``[i_t, a_{t-1}]``);
  zero where an episode (re)starts;
* ``state = [z_t, h_t, v_t]`` with ``v_t`` the measured ``velocity`` (v, ω): 32 + 256 + 2 = 290.

``tuner.state`` chooses other states for diagnosis and ablation: ``zv`` (``[z, v]``, no memory),
``oracle`` (ground-truth context one-hot, ``v`` and the gap to the nearest person) and ``scan``
(the raw lidar ranges and ``v``, no world model: the paper's 722-d variant, here beams + 2).

``h`` and ``c`` ride in the tensordict (so partial resets and collectors handle them like any
observation). Both networks are frozen (no gradients, eval mode). A network that the chosen state
does not read is not run: ``z`` stays zero for ``oracle`` and ``scan`` (no encoding), ``h`` and
``c`` stay zero for every state but ``zhv`` (no MDN-RNN step); the keys stay, so the specs do not
depend on the state.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.modules.vae import costmap_to_unit

STATES = ("zhv", "zv", "oracle", "scan")  # tuner.state: what the tuner sees (WorldModelTransform)


class WorldModelTransform(Transform):
    """Adds ``z``, ``h``, ``c`` and ``state`` to a NavEnv's observations (see module docstring).

    ``vae`` must provide ``encode(x [B,1,64,64]) -> (mu, logvar)``; ``mdnrnn`` must provide
    ``step(z [B,L], a [B,3], (h, c)) -> (pi, mu, log_sigma, (h, c))`` and ``hidden`` (int).
    """

    def __init__(
        self,
        vae: nn.Module,
        mdnrnn: nn.Module,
        latent_dim: int,
        hidden: int,
        compile_encoder: bool = False,
        encoder_bf16: bool = False,
        state: str = "zhv",
    ) -> None:
        """``state`` (:data:`STATES`): what ``state`` holds. ``zhv``: ``[z, h, v]``, the paper's;
        ``zv``: ``[z, v]``, without the MDN-RNN's memory; ``oracle``: ``[context one-hot (4),
        v (2), human_gap (1)]``, the ground truth (a diagnosis: can the learner reach the tuned
        oracle when its state is perfect?); ``scan``: ``[scan (m, num_beams), v]``, the raw lidar
        (an ablation of the world model). ``z``, ``h`` and ``c`` are computed only where the state
        reads them (else zeros).

        ``compile_encoder``: ``torch.compile`` the VAE encoder for the every-step encoding of
        the whole batch (equal to eager to float rounding; the first step compiles, a few
        seconds). Partial resets (other batch sizes) stay eager.

        ``encoder_bf16``: every encoding under bfloat16 autocast (the convolutions' inputs and
        weights rounded to bf16, fp32 accumulation), like TF32 convolutions on a GPU: ~1.7x
        faster on a CPU with native bf16 (AVX512-BF16 / AMX; slower on one without). ``z`` moves
        by ~1 % of the VAE posterior's standard deviation (median; 11 % at most on a pipeline's
        cost-maps, docs/results/2026-12-14_compiled_sim)."""
        if state not in STATES:
            raise ValueError(f"config 'tuner.state': {state!r} is not one of {', '.join(STATES)}")
        super().__init__(
            in_keys=[
                "costmap",
                "velocity",
                "cmd_vel",
                "inflation_radius",
                "context",
                "human_gap",
                "scan",
            ],
            out_keys=["z", "h", "c", "state"],
        )
        self.state = state
        self.uses_z = state in ("zhv", "zv")  # the VAE encodes each step's cost-map
        self.uses_h = state == "zhv"  # the MDN-RNN steps its memory
        self.vae, self.mdnrnn = vae.eval(), mdnrnn.eval()
        for p in list(self.vae.parameters()) + list(self.mdnrnn.parameters()):
            p.requires_grad_(False)
        self.latent_dim, self.hidden = latent_dim, hidden
        self.scan_beams: int | None = None  # the lidar's width (state "scan"): from the env's spec
        self.encoder_bf16 = encoder_bf16
        self._step_encoder = (
            torch.compile(self.vae.encode, dynamic=False) if compile_encoder else self.vae.encode
        )

    @property
    def state_dim(self) -> int:
        if self.state == "oracle":
            return len(CONTEXTS) + 3
        if self.state == "scan":
            if self.scan_beams is None:
                raise ValueError(
                    "tuner.state 'scan': the state's width is the lidar's; set scan_beams (or "
                    "attach the transform to an env) first"
                )
            return self.scan_beams + 2
        return self.latent_dim + (self.hidden if self.state == "zhv" else 0) + 2

    @torch.no_grad()
    def _encode(self, costmap: torch.Tensor, every_step: bool = False) -> torch.Tensor:
        """``z`` of the cost-maps ``[N, 1, H, W]`` (``[N, latent_dim]``; zeros, no encoding,
        where the state does not read ``z``)."""
        if not self.uses_z:
            return torch.zeros(costmap.shape[0], self.latent_dim, device=costmap.device)
        encoder = self._step_encoder if every_step else self.vae.encode
        x = costmap_to_unit(costmap)
        with torch.autocast(x.device.type, torch.bfloat16, enabled=self.encoder_bf16):
            return encoder(x)[0].float()

    def _write(
        self, td: TensorDictBase, z: torch.Tensor, h: torch.Tensor, c: torch.Tensor
    ) -> TensorDictBase:
        td.set("z", z)
        td.set("h", h)
        td.set("c", c)
        v = td.get("velocity")
        if self.state == "zhv":
            parts = [z, h, v]
        elif self.state == "zv":
            parts = [z, v]
        elif self.state == "scan":
            parts = [td.get("scan").to(v.dtype), v]
        else:
            context = torch.nn.functional.one_hot(td.get("context").long(), len(CONTEXTS))
            parts = [context.to(v.dtype), v, td.get("human_gap").to(v.dtype)]
        return td.set("state", torch.cat(parts, -1))

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        costmap = tensordict_reset.get("costmap")
        batch = tensordict_reset.batch_size
        shape = (*batch, self.hidden)
        h = torch.zeros(shape, device=costmap.device)
        c = torch.zeros(shape, device=costmap.device)
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is not None and "h" in tensordict.keys():  # keep the memory of envs not reset
            keep = ~reset.reshape(*batch, 1)
            h = torch.where(keep, tensordict.get("h"), h)
            c = torch.where(keep, tensordict.get("c"), c)
            # Encode only the new episodes' cost-maps (the others keep their z: same map).
            idx = reset.reshape(-1).nonzero().squeeze(-1)
            z = tensordict.get("z").reshape(-1, self.latent_dim).clone()
            z[idx] = self._encode(costmap.reshape(-1, *costmap.shape[-3:])[idx])
            return self._write(tensordict_reset, z.reshape(*batch, self.latent_dim), h, c)
        return self._write(tensordict_reset, self._encode(costmap), h, c)

    @torch.no_grad()
    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        h, c = tensordict.get("h"), tensordict.get("c")
        if self.uses_h:
            action = torch.cat(
                [next_tensordict.get("cmd_vel"), next_tensordict.get("inflation_radius")], -1
            )
            _, _, _, (h, c) = self.mdnrnn.step(tensordict.get("z"), action, (h, c))
        z = self._encode(next_tensordict.get("costmap"), every_step=True)
        return self._write(next_tensordict, z, h, c)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(
            "WorldModelTransform needs the previous step: use it inside a TransformedEnv"
        )

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        batch = observation_spec.shape
        dev = observation_spec.device
        if "scan" in observation_spec.keys():
            self.scan_beams = int(observation_spec["scan"].shape[-1])
        for key, dim in (
            ("z", self.latent_dim),
            ("h", self.hidden),
            ("c", self.hidden),
            ("state", self.state_dim),
        ):
            observation_spec[key] = Unbounded(shape=(*batch, dim), device=dev)
        return observation_spec
