"""What the discounted objective makes optimal: the advantage of a slow detour, measured by
branching the simulation (issue 16, item 4).

python experiments/slow_step_advantage.py                       # sets 1 (fast) and 4 (slow), w = 1
python experiments/slow_step_advantage.py reward.w=2 slow_set=3

``envs`` paired envs drive ``fast_set`` for ``branch_at`` steps; there the simulation is copied
(``NavEnv.runtime_state``: robots, crowds, plans, random generator) and driven on twice: (A) the
fast set until the episode ends, (B) ``slow_set`` for ``slow_steps`` steps, then the fast set.
Per env and discount ``gamma``, the advantage of the detour is ``G_gamma(B) - G_gamma(A)``, with
``G_gamma = sum_t gamma^t r_t`` over the env's reward from the branch on (the paper's per-step
reward and the collision penalty); an env whose episode does not end within ``horizon`` steps in
both branches is left out (and counted). gamma = 1 is the evaluation's metric (undiscounted). A positive mean says that the discounted objective prefers the slow detour, which
the metric punishes. States near an obstacle (the smallest lidar range below ``reward.d``, where
the reward's ``-w |v|`` term makes slow steps cheaper) and away from one are reported apart.
Writes ``output`` (markdown) under the run folder and prints it.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from stage_main import absolute_paths
from tqdm import tqdm

from ptdrl.envs.factory import make_nav_env
from ptdrl.evaluation.stats import mean_ci


def drive_sets(env, td, sets: list[int], alive: torch.Tensor):
    """Step with set ``sets[t]`` at step ``t`` (all envs). Returns the rewards ``[T, B]`` of the
    envs still in their episode (0 after it ended), the final ``alive [B]`` mask, the last
    observation and ``steps [B]``, the steps each env drove in its episode (its ending one
    included)."""
    b = env.batch_size[0]
    rewards = []
    alive = alive.clone()
    steps = torch.zeros(b, dtype=torch.long)
    for s in sets:
        td.set("action", torch.full((b,), s, dtype=torch.long))
        td = env.step(td).get("next")
        rewards.append(torch.where(alive, td.get("reward")[:, 0].double(), 0.0))
        steps += alive
        alive &= ~td.get("done")[:, 0]
        if not bool(alive.any()):
            break
    return torch.stack(rewards), alive, td, steps


def _discounted(rewards: torch.Tensor, gamma: float) -> torch.Tensor:
    """``sum_t gamma^t r_t`` per env: ``rewards [T, B]`` -> ``[B]``."""
    powers = gamma ** torch.arange(rewards.shape[0], dtype=torch.float64)
    return (powers[:, None] * rewards).sum(0)


def branch(cfg: dict, at: int, seed: int) -> dict[str, np.ndarray]:
    """One batch branched after ``at`` fast steps: per env still in its first episode there
    whose episode ended within ``horizon`` steps in both branches, ``near`` (bool), ``to_goal``
    (m along the plan) and ``adv_<gamma>`` (the detour's advantage); and ``cut``, how many envs
    did not end in time."""
    env = make_nav_env(cfg, batch_size=int(cfg["envs"]), seed=seed)
    b, names = env.batch_size[0], env.param_sets.names
    for key in ("fast_set", "slow_set"):
        if not 0 <= int(cfg[key]) < len(names):
            raise ValueError(f"config '{key}': {cfg[key]} is not a set index (sets {names})")
    fast, slow, horizon = int(cfg["fast_set"]), int(cfg["slow_set"]), int(cfg["horizon"])
    start = torch.ones(b, dtype=torch.bool)
    _, alive, td, _ = drive_sets(env, env.reset(), [fast] * at, start)
    near = env.world.ranges.amin(1) < float(cfg["reward"]["d"])
    to_goal = env.world.distance_to_goal()
    state, obs = env.runtime_state(), td.clone()
    returns, ended = {}, alive.clone()
    for name, sets in (
        ("fast", [fast] * horizon),
        ("detour", [slow] * int(cfg["slow_steps"]) + [fast] * (horizon - int(cfg["slow_steps"]))),
    ):
        env.load_runtime_state(state)
        returns[name], still, _, _ = drive_sets(env, obs.clone(), sets, alive)
        ended &= ~still
    keep = (alive & ended).numpy()  # in its first episode at the branch, ended in both branches
    out = {"near": near.numpy()[keep], "to_goal": to_goal.numpy()[keep]}
    out["cut"] = np.array([int((alive & ~ended).sum())])
    for g in cfg["gammas"]:
        fast_g = _discounted(returns["fast"], float(g))
        detour_g = _discounted(returns["detour"], float(g))
        out[f"adv_{g:g}"] = (detour_g - fast_g).numpy()[keep]
    return out


def table(rows: dict[str, np.ndarray], gammas: list[float]) -> str:
    """Per group (near an obstacle / not) and discount: envs, mean advantage ± 95 % CI, share
    of envs where the detour wins."""
    lines = [
        "| states | envs | " + " | ".join(f"γ = {g:g}" for g in gammas) + " |",
        "|---|---|" + "---|" * len(gammas),
    ]
    for label, mask in (("near an obstacle", rows["near"]), ("away from obstacles", ~rows["near"])):
        cells = []
        for g in gammas:
            adv = rows[f"adv_{g:g}"][mask]
            mean, half = mean_ci(adv)
            share = float((adv > 0).mean()) if adv.size else float("nan")
            cells.append(f"{mean:+.2f} ± {half:.2f} ({share:.0%} > 0)")
        lines.append(f"| {label} | {int(mask.sum())} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@hydra.main(version_base=None, config_path="../conf", config_name="slow_step_advantage")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = absolute_paths(OmegaConf.to_container(cfg, resolve=True))
    if int(c["slow_steps"]) >= int(c["horizon"]) or not c["gammas"]:
        raise ValueError("config: need slow_steps < horizon and at least one gamma")
    parts = []
    for i, at in enumerate(tqdm(c["branch_at"], desc="branch points", disable=not c["progress"])):
        parts.append(branch(c, int(at), int(c["seed"]) + i))
    rows = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    text = (
        f"Detour: set {c['slow_set']} for {c['slow_steps']} steps, then set {c['fast_set']}, "
        f"against set {c['fast_set']} throughout; branch after {c['branch_at']} steps, "
        f"{c['envs']} envs each, w = {c['reward']['w']:g}, d = {c['reward']['d']:g} m, "
        f"seed {c['seed']}. Advantage = detour − fast, discounted return from the branch.\n\n"
        + table(rows, [float(g) for g in c["gammas"]])
        + f"\n\nMedian distance to the goal at the branch: {np.median(rows['to_goal']):.1f} m; "
        f"envs left out (not ended within {c['horizon']} steps in both branches): "
        f"{int(rows['cut'].sum())}.\n"
    )
    out = Path(HydraConfig.get().runtime.output_dir) / c["output"]
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
