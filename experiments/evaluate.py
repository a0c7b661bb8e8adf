"""Evaluate Default, APPLD (+ oracle), random and fixed sets and PTDRL policies on paired routes.

    python experiments/evaluate.py classifier=RUN/context_classifier.pt \\
        'ptdrl=[{name: PTDRL-8, ddqn: RUN/checkpoint.pt, vae: RUN/vae.pt, mdnrnn: RUN/mdnrnn.pt, params: ptdrl8}]'
    python experiments/evaluate.py ... map=aws_hospital episodes=30
    python experiments/evaluate.py baselines=[default,appld_oracle] episodes=5   # no PTDRL, quick

Options: ``conf/evaluate.yaml`` and ``conf/stage/evaluate.yaml``. Writes ``results.md``,
``results.json``, ``records.csv``, ``value_function_w*.png``, ``trajectories.png`` and
``episode.gif`` to the run folder (see :func:`ptdrl.evaluation.stage.run_evaluate`).
"""

from __future__ import annotations

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from ptdrl.evaluation.stage import run_evaluate


@hydra.main(version_base=None, config_path="../conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = OmegaConf.to_container(cfg, resolve=True)
    if c["map"].get("path"):
        c["map"]["path"] = to_absolute_path(c["map"]["path"])
    if c.get("classifier"):
        c["classifier"] = to_absolute_path(c["classifier"])
    for entry in c.get("ptdrl") or []:
        for key in ("ddqn", "vae", "mdnrnn"):
            if entry.get(key):
                entry[key] = to_absolute_path(entry[key])
    run_evaluate(c, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    main()
