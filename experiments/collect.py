"""Collect the world-model dataset: NavEnv + random parameter switching -> memmap TensorDict.

    python experiments/collect.py [total_frames=36000] [crowd.num_humans=20] [output=DIR]

Rerunning with the same ``output`` resumes a killed collection.
"""

from __future__ import annotations

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from ptdrl.collectors.dataset import collect_dataset
from ptdrl.collectors.random_switch import RandomSwitchPolicy
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.build import load_map, plan_fields


@hydra.main(version_base=None, config_path="../conf", config_name="collect")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = OmegaConf.to_container(cfg, resolve=True)
    occ = load_map(c["map"])
    fields = plan_fields(occ, c["map"], c["robot"]["radius"])

    def make_env(seed: int):
        return make_nav_env(c, batch_size=c["batch_size"], seed=seed, occ_map=occ, fields=fields)

    def make_policy(env, seed: int):
        return RandomSwitchPolicy(
            len(env.param_sets), env.batch_size[0], c["min_hold"], c["max_hold"], seed
        )

    data = collect_dataset(
        make_env, make_policy, c["output"], c["total_frames"], c["frames_per_batch"], c["seed"]
    )
    episodes = int(data["episode"].unique().numel())
    print(f"{data.shape[0]} steps, {episodes} episodes in {c['output']}")


if __name__ == "__main__":
    main()
