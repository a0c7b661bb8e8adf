"""Roll out one NavEnv episode (a fixed, random or trained parameter-set policy) and write a GIF.

python experiments/render_episode.py                          # set 0 held fixed, local view
python experiments/render_episode.py policy=random steps=100 crowd.num_humans=40
python experiments/render_episode.py policy=3 zoom=null every=5 output=whole_map.gif
python experiments/render_episode.py policy=tuner run=outputs/pipeline/<date>   # a trained tuner

Options (``conf/render_episode.yaml``): ``policy`` (set index, ``random`` or ``tuner``), ``run``
(the trained run for ``policy=tuner``), ``steps`` (max frames), ``every`` (render every k-th
step), ``env_index``, ``zoom`` (m), ``fps``, ``output``.

``policy=tuner`` drives the rendered env with :class:`ptdrl.tuner.inference.Tuner`, fed what a
robot would publish (the cost-map window, the measured velocity, the twist sent): the deployment
path, which ``tests/test_tuner_inference.py`` checks against the evaluation policy. The env takes
the run's parameter sets from its checkpoint; the other envs of the batch hold set 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import get_original_cwd
from omegaconf import DictConfig, OmegaConf
from stage_main import absolute_paths
from tqdm import tqdm

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.render import WorldView, check_episode_path, render_env, save_episode
from ptdrl.params import ParameterSets
from ptdrl.tuner.inference import Tuner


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
    if c["fps"] is not None and not float(c["fps"]) > 0:
        raise ValueError(f"fps must be > 0 frames per second (or null: real time), got {c['fps']}")
    policy = str(c["policy"]).lower()
    tuner = _load_tuner(c) if policy == "tuner" else None
    sets = (
        None if tuner is None else ParameterSets(tuner.names, tuner.table, "the run's checkpoint")
    )
    env = make_nav_env(c, batch_size=index + 1, param_sets=sets, base_dir=get_original_cwd())
    n_sets, b = len(env.param_sets), env.batch_size[0]
    fixed, generator = None, None
    if policy == "random":
        generator = torch.Generator().manual_seed(int(c["env"]["seed"]))
    elif tuner is None:
        fixed = int(policy) if policy.lstrip("-").isdigit() else None
        if fixed is None or not 0 <= fixed < n_sets:
            raise ValueError(
                f"policy={c['policy']} is not a set index (0..{n_sets - 1}) or 'random' or 'tuner'"
            )

    td = env.reset()
    view = WorldView(zoom)  # one figure for every frame
    frames = [render_env(env, index, zoom=zoom, view=view)]
    outcome, step, cmd_vel, chosen = "frame limit", 0, None, []
    with tqdm(total=(max_frames - 1) * every, desc="episode", unit="step") as bar:
        while len(frames) < max_frames:
            if generator is not None:
                action = torch.randint(0, n_sets, (b,), generator=generator)
            elif tuner is not None:
                window = _window(td["costmap"][index, 0], tuner.costmap_geometry)
                choice = tuner.step(window, td["velocity"][index].cpu().numpy(), cmd_vel)
                action = torch.zeros(b, dtype=torch.long)
                action[index] = choice.index
                chosen.append(choice.name)
            else:
                action = torch.full((b,), fixed, dtype=torch.long)
            td["action"] = action.to(env.device)
            td = env.step(td)["next"]
            cmd_vel = td["cmd_vel"][index].cpu().numpy()
            step += 1
            bar.update(1)
            done = bool(td["done"][index])
            if done or step % every == 0:
                frames.append(render_env(env, index, zoom=zoom, view=view))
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
    if chosen:
        names, counts = np.unique(np.asarray(chosen), return_counts=True)
        share = ", ".join(
            f"set {n} {k / len(chosen):.0%}" for n, k in zip(names, counts, strict=True)
        )
        print(f"the tuner chose: {share}")
    print(f"wrote {out.resolve()}")


def _load_tuner(c: dict) -> Tuner:
    """The trained tuner of ``run`` (a pipeline run folder with vae/, mdnrnn/, ddqn/)."""
    if not c.get("run"):
        raise ValueError("policy=tuner needs run=<a finished pipeline run folder>")
    run = Path(c["run"])
    if not run.is_dir():
        raise FileNotFoundError(f"run={run}: no such folder (a finished pipeline run)")
    tuner = Tuner.load(run)
    geometry = tuner.costmap_geometry
    cost = c["costmap"]
    if int(cost["size_cells"]) != geometry["size_cells"] or not math.isclose(
        float(cost["resolution"]), geometry["resolution"]
    ):
        raise ValueError(
            f"run={run} was trained on a {geometry['size_cells']}-cell cost-map at "
            f"{geometry['resolution']} m; this config has costmap.size_cells={cost['size_cells']}"
            f" and costmap.resolution={cost['resolution']}"
        )
    return tuner


def _window(costmap: torch.Tensor, geometry: dict) -> np.ndarray:
    """The ``[S, S]`` cost-map window a robot publishes, from the env's zero-padded observation."""
    s = geometry["size_cells"]
    lo = (costmap.shape[-1] - s) // 2
    return costmap[lo : lo + s, lo : lo + s].cpu().numpy()


if __name__ == "__main__":
    main()
