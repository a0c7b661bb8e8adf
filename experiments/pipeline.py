"""The whole PTDRL method in one command: collect -> vae -> mdnrnn -> appld -> baselines -> ddqn
-> evaluate.

    python experiments/pipeline.py                    # default preset on the procedural hospital
    python experiments/pipeline.py preset=smoke       # minutes (CI)
    python experiments/pipeline.py -m reward.w=1,2 reward.d=0.5,0.75,1.0

See ``conf/pipeline.yaml`` and :mod:`ptdrl.pipeline` (stage folders keyed by config, reuse).
"""

from __future__ import annotations

import json
import logging

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from stage_main import absolute_paths

from ptdrl.pipeline import run_pipeline

log = logging.getLogger(__name__)


@hydra.main(version_base=None, config_path="../conf", config_name="pipeline")
def main(cfg: DictConfig) -> None:
    c = absolute_paths(OmegaConf.to_container(cfg, resolve=True))
    results = run_pipeline(c, HydraConfig.get().runtime.output_dir)
    walls = {name: round(r["wall_s"], 1) for name, r in results.items()}
    log.info(
        "wall-clock (s): %s",
        json.dumps({"wall_s": walls, "total_s": round(sum(walls.values()), 1)}),
    )


if __name__ == "__main__":
    main()
