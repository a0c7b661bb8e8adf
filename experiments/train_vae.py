"""Train the ConvVAE of the world model on collected cost-maps.

    python experiments/train_vae.py data=outputs/collect/<run>/dataset   # a collected dataset
    python experiments/train_vae.py data=synthetic                        # a generated one
    python experiments/train_vae.py data=synthetic smoke=true             # CI: seconds

Options (``conf/train_vae.yaml``): ``data`` (required: the folder written by
``experiments/collect.py``, or a bare memory-mapped TensorDict with ``costmap`` uint8
``[N, 1, 64, 64]`` on ROS's 0-100 scale and ``episode`` ``[N]``; ``synthetic`` generates
:func:`~ptdrl.collectors.synthetic.make_synthetic_costmap_dataset` in the run folder), the model
(``vae``), the loss (``loss``), Adam (``lr``, ``batch_size``), ReduceLROnPlateau
(``scheduler``), ``early_stopping``, ``max_epochs``, the held-out split (``val_fraction`` of the
episode ids, seeded: no episode is in both sets), ``device``, ``seed``; ``smoke=true`` applies
``smoke_overrides``.

Writes to the Hydra run folder: ``vae.pt`` (the best checkpoint by val loss, written atomically:
``config`` (the model's), ``state_dict``, ``train_config``, ``epoch``, ``val_metrics``,
``val_episodes``, ``data``; load it with :func:`ptdrl.modules.vae.load_vae`), ``metrics.csv`` (per
epoch; epoch 0 is the untrained model), ``loss_curves.png``, ``reconstructions.png`` (held-out
cost-maps above their reconstructions from ``z = mu``) and ``split.json`` (episode ids). Prints
the held-out per-pixel reconstruction error (0-1 scale) of the best checkpoint at the end.

:func:`ptdrl.training.vae.train_vae` runs the same without Hydra (the pipeline and the tests
call it).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from ptdrl.training.vae import train_vae


@hydra.main(version_base=None, config_path="../conf", config_name="train_vae")
def main(cfg: DictConfig) -> None:
    c = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # 'data' is required
    torch.set_num_threads(int(c.get("num_threads", 1)))
    if str(c["data"]) != "synthetic":
        c["data"] = to_absolute_path(str(c["data"]))
    out = Path(HydraConfig.get().runtime.output_dir)
    result = train_vae(c, out)
    print(json.dumps(result, indent=1))
    print(f"wrote {out.resolve()}")


if __name__ == "__main__":
    main()
