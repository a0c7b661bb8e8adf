"""Collect the world-model dataset: NavEnv + random parameter switching -> memmap TensorDict.

    python experiments/collect.py [total_frames=36000] [crowd.num_humans=20] [output=DIR]

Rerunning with the same ``output`` resumes a killed collection.
"""

from __future__ import annotations

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from ptdrl.collectors.stage import run_collect


@hydra.main(version_base=None, config_path="../conf", config_name="collect")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = OmegaConf.to_container(cfg, resolve=True)
    data = run_collect(c, c, c["output"])
    episodes = int(data["episode"].unique().numel())
    print(f"{data.shape[0]} steps, {episodes} episodes in {c['output']}")


if __name__ == "__main__":
    main()
