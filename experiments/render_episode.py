"""Roll out one NavEnv episode (a fixed or random parameter-set policy) and write a GIF of it.

python experiments/render_episode.py                          # set 0 held fixed, local view
python experiments/render_episode.py policy=random steps=100 crowd.num_humans=40
python experiments/render_episode.py policy=3 zoom=null every=5 output=whole_map.gif

Options (``conf/render_episode.yaml``): ``policy`` (set index or ``random``), ``steps`` (max
frames), ``every`` (render every k-th step), ``env_index``, ``zoom`` (m), ``fps``, ``output``.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import get_original_cwd
from omegaconf import DictConfig, OmegaConf
from stage_main import absolute_paths
from tqdm import tqdm

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.render import check_episode_path, render_env, save_episode


@hydra.main(version_base=None, config_path="../conf", config_name="render_episode")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = absolute_paths(OmegaConf.to_container(cfg, resolve=True))
    index, every, max_frames = int(c["env_index"]), int(c["every"]), int(c["steps"])
    if index < 0 or every < 1 or max_frames < 1:
        raise ValueError("need env_index >= 0, every >= 1 and steps >= 1")
    zoom = None if c["zoom"] is None else float(c["zoom"])
    out = Path(c["output"])
    if not out.is_absolute():  # relative to this run's Hydra output folder
        out = Path(HydraConfig.get().runtime.output_dir) / out
    check_episode_path(out)  # fail before the rollout, not after
    env = make_nav_env(c, batch_size=index + 1, base_dir=get_original_cwd())
    n_sets, b = len(env.param_sets), env.batch_size[0]
    if str(c["policy"]).lower() == "random":
        generator = torch.Generator().manual_seed(int(c["env"]["seed"]))
        fixed = None
    else:
        fixed = int(c["policy"])
        if not 0 <= fixed < n_sets:
            raise ValueError(f"policy {fixed} is not a set index (0..{n_sets - 1}) or 'random'")

    td = env.reset()
    frames = [render_env(env, index, zoom=zoom)]
    outcome, step = "frame limit", 0
    with tqdm(total=(max_frames - 1) * every, desc="episode", unit="step") as bar:
        while len(frames) < max_frames:
            if fixed is None:
                action = torch.randint(0, n_sets, (b,), generator=generator)
            else:
                action = torch.full((b,), fixed, dtype=torch.long)
            td["action"] = action.to(env.device)
            td = env.step(td)["next"]
            step += 1
            bar.update(1)
            done = bool(td["done"][index])
            if done or step % every == 0:
                frames.append(render_env(env, index, zoom=zoom))
                bar.set_postfix(frames=len(frames), refresh=False)
            if done:
                if bool(td["collision"][index]):
                    outcome = "collision"
                elif bool(td["success"][index]):
                    outcome = "success"
                else:
                    outcome = "time-out"
                break
    fps = c["fps"] if c["fps"] is not None else 1.0 / (env.episode_cfg.dt * every)
    out = save_episode(frames, out, fps=float(fps))
    print(f"{outcome} after {step} steps, {len(frames)} frames")
    print(f"wrote {out.resolve()}")


if __name__ == "__main__":
    main()
