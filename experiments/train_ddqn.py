"""Stage 4: train the DDQN parameter tuner on NavEnv + the frozen world model.

    python experiments/train_ddqn.py vae=RUN/vae.pt mdnrnn=RUN/mdnrnn.pt
    python experiments/train_ddqn.py vae=... mdnrnn=... ddqn.total_frames=20000 num_envs=16
    python experiments/train_ddqn.py vae=... mdnrnn=... hydra.run.dir=<killed run> resume=true

Options: ``conf/train_ddqn.yaml`` (stage) and ``conf/ddqn/default.yaml`` (the algorithm, see
:class:`ptdrl.training.ddqn.DDQNConfig`), plus every NavEnv group (map, crowd, params, reward...).
Writes to the run folder: ``checkpoint.pt`` (everything to resume; atomic), ``metrics.csv`` (one
row per collector batch), ``episodes.csv``, ``logs/`` (TorchRL logger), ``learning_curve.png``,
and ``report.md`` / ``report.json`` (the greedy tuner against the Default set on fixed routes).
:func:`ptdrl.training.ddqn_stage.run_ddqn` does the same without Hydra (the pipeline calls it).
"""

from __future__ import annotations

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from ptdrl.training.ddqn_stage import run_ddqn


@hydra.main(version_base=None, config_path="../conf", config_name="train_ddqn")
def main(cfg: DictConfig) -> None:
    c = OmegaConf.to_container(cfg, resolve=True)
    c["vae"], c["mdnrnn"] = to_absolute_path(c["vae"]), to_absolute_path(c["mdnrnn"])
    if c["map"].get("path"):
        c["map"]["path"] = to_absolute_path(c["map"]["path"])
    run_ddqn(c, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    main()
