"""Train the MDN-RNN on VAE latents of a collected dataset, against a persistence baseline.

    python experiments/train_mdnrnn.py dataset=DIR vae=VAE.pt          # encode, cache, train
    python experiments/train_mdnrnn.py latents=RUN/latents.pt          # reuse encoded latents
    python experiments/train_mdnrnn.py latents=... train.max_steps=500 # smoke run

Options: ``conf/train_mdnrnn.yaml``. The cost-maps (uint8, 0-100) are encoded once to the VAE
mean (``costmap / 100``, batched, no grad) and cached with the action features
(``action_keys``, default ``[cmd_vel, inflation_radius]``: the ``a_t`` that
``WorldModelTransform`` feeds the MDN-RNN) in ``latents.pt`` in the run dir. Episodes are split
into train / validation (early stopping) / test (the reported numbers). Row ``t`` gives
``(z_t, a_t)``, row ``t + 1`` of the same episode the target ``z_{t+1}``.

Writes in the run dir: ``mdnrnn.pt`` (best validation checkpoint, written atomically),
``metrics.csv`` (one row per evaluation), ``loss_curve.png``, ``results.json``, and prints the
test NLL per latent dim of the MDN-RNN and of the persistence baseline
``z_{t+1} ~ N(z_t, diag(sigma^2))`` (``sigma^2`` per dim, closed form on the training split).
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from ptdrl.training.mdnrnn import encode_dataset, load_latents, print_results, train_mdnrnn


@hydra.main(version_base=None, config_path="../conf", config_name="train_mdnrnn")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(int(cfg.num_threads))
    c = OmegaConf.to_container(cfg, resolve=True)
    out = Path(HydraConfig.get().runtime.output_dir)
    if c["latents"]:
        latents = load_latents(to_absolute_path(c["latents"]))
    else:
        if not c["dataset"] or not c["vae"]:
            raise ValueError("give dataset=DIR and vae=CHECKPOINT (or latents=latents.pt)")
        latents = encode_dataset(
            c, to_absolute_path(c["dataset"]), to_absolute_path(c["vae"]), out / "latents.pt"
        )
    results = train_mdnrnn(c, latents, out)
    print_results(results)
    verdict = (
        "beats" if results["test_nll_mdnrnn"] < results["test_nll_persistence"] else "does NOT beat"
    )
    print(f"the MDN-RNN {verdict} persistence; checkpoint {results['checkpoint']}")


if __name__ == "__main__":
    main()
