"""How much can switching parameter sets gain over the best fixed set (issue 16, item 4)?

python experiments/switching_headroom.py                      # base set 1 among sets 0-7, w = 1
python experiments/switching_headroom.py reward.w=2 base_set=0

A rollout oracle (one step of policy iteration on the true simulator): ``envs`` paired envs drive
``base_set`` for ``branch_at`` steps; there the simulation is copied (``NavEnv.runtime_state``)
and driven on once per set ``a``: ``a`` for ``hold_steps`` steps (one decision), then the base
set until the episode ends. The advantage ``A(s, a) = G(a) - G(base)`` is the difference of the
undiscounted returns from the branch (the evaluation's metric). ``A(s, a) > 0`` says that
leaving the fixed set for one decision pays in state ``s``: the table shows how often and by how
much, per ground-truth context. (It does not add up to a per-route gain: the states before one
avoidable mishap all show the same advantage, and only one switch is needed.)

Each state is driven ``replicates`` times, each time with the crowd's random generator reseeded
at the branch (the same stream for every set of one replicate: common random numbers). The
best set picked from one replicate's noisy returns is scored on another replicate: that
*cross-validated headroom* is what an oracle with one noisy look ahead would gain, and does not
profit from noise; the mean over replicates of ``max_a A`` (the *in-sample headroom*) does,
and bounds it from above. Envs not in their first episode at the branch, or not ended within
``horizon`` steps in every branch, are left out (and counted). Writes ``output`` (markdown)
under the run folder and prints it, with the per-state data (``.npz``) and a box plot (``.png``).
"""

from __future__ import annotations

from pathlib import Path

import hydra
import matplotlib
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from slow_step_advantage import drive_sets
from stage_main import absolute_paths
from tqdm import tqdm

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.factory import make_nav_env
from ptdrl.evaluation.stats import mean_ci
from ptdrl.params import parameter_sets_from_config

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # (after the backend is chosen)


def branch(cfg: dict, at: int, seed: int) -> dict[str, np.ndarray]:
    """One batch branched after ``at`` base-set steps. Per kept env: ``context`` (index into
    ``CONTEXTS`` at the branch), ``route_steps`` (``at`` + the base set's steps to the end) and
    ``adv [R, N]`` (replicate × set: ``G(set) - G(base)``); and ``cut``, envs left out because
    some branch did not end within ``horizon`` steps."""
    env = make_nav_env(cfg, batch_size=int(cfg["envs"]), seed=seed)
    b, n = env.batch_size[0], len(env.param_sets)
    base, hold, horizon = int(cfg["base_set"]), int(cfg["hold_steps"]), int(cfg["horizon"])
    replicates = int(cfg["replicates"])
    start = torch.ones(b, dtype=torch.bool)
    _, alive, td, _ = drive_sets(env, env.reset(), [base] * at, start)
    context = env.ground_truth_contexts()
    state, obs = env.runtime_state(), td.clone()
    returns = torch.zeros(replicates, n, b, dtype=torch.float64)
    ended = alive.clone()
    for r in range(replicates):
        for a in range(n):
            env.load_runtime_state(state)
            env.world.generator.manual_seed(seed * 1_000 + r)  # one crowd stream per replicate
            sets = [a] * hold + [base] * (horizon - hold)
            rewards, still, _, steps = drive_sets(env, obs.clone(), sets, alive)
            returns[r, a] = rewards.sum(0)
            ended &= ~still
            if a == base and r == 0:
                base_steps = steps  # [B]: the base set's steps from the branch to the end
    keep = alive & ended
    adv = (returns - returns[:, base : base + 1]).permute(2, 0, 1)  # [B, R, N]
    return {
        "context": context[keep].numpy(),
        "route_steps": (at + base_steps[keep]).numpy(),
        "adv": adv[keep].numpy(),
        "cut": np.array([int((alive & ~ended).sum())]),
    }


def headroom(adv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per state, from ``adv [S, R, N]``: the cross-validated headroom (the set best on replicate
    ``r`` scored on replicate ``r + 1``, averaged over ``r``; the base set's own advantage is 0,
    so it is never negative in-sample) and the in-sample one (mean over replicates of the max)."""
    s, r, _ = adv.shape
    if r < 2:
        raise ValueError(f"config 'replicates': the cross-validated headroom needs >= 2, got {r}")
    picked = adv.argmax(2)  # [S, R]
    rows = np.arange(s)
    cross = np.mean([adv[rows, (k + 1) % r, picked[:, k]] for k in range(r)], axis=0)
    return cross, adv.max(2).mean(1)


def table(rows: dict[str, np.ndarray], names: list[str], base: int) -> str:
    """Markdown: per context (and all states), the mean advantage of every set and both headrooms,
    ± 95 % CI over states."""
    adv = rows["adv"]  # [S, R, N]
    cross, in_sample = headroom(adv)
    head = (
        "| states | n | "
        + " | ".join(f"set {x}" for i, x in enumerate(names) if i != base)
        + " | headroom (cross-validated) | headroom (in-sample) | best set (share of states) |"
    )
    lines = [head, "|---|---|" + "---|" * (len(names) - 1) + "---|---|---|"]
    groups = [("all", np.ones(len(adv), dtype=bool))]
    groups += [(c, rows["context"] == i) for i, c in enumerate(CONTEXTS)]
    for label, mask in groups:
        if not mask.any():
            continue
        cells = []
        for i in range(len(names)):
            if i != base:
                mean, half = mean_ci(adv[mask][:, :, i].mean(1))
                cells.append(f"{mean:+.1f} ± {half:.1f}")
        mean_adv = adv[mask].mean(1)  # [S, N]
        best = np.bincount(mean_adv.argmax(1), minlength=len(names)) / int(mask.sum())
        top = ", ".join(f"{names[i]} {best[i]:.0%}" for i in np.argsort(-best)[:3] if best[i] > 0)
        cv, ins = mean_ci(cross[mask]), mean_ci(in_sample[mask])
        lines.append(
            f"| {label} | {int(mask.sum())} | "
            + " | ".join(cells)
            + f" | {cv[0]:+.2f} ± {cv[1]:.2f} | {ins[0]:+.2f} ± {ins[1]:.2f} | {top} |"
        )
    return "\n".join(lines)


def plot(rows: dict[str, np.ndarray], names: list[str], base: int, path: Path) -> None:
    """Box plot per set of its advantage over the base set (mean over replicates, one point per
    state), beside the two headrooms; a line at 0."""
    adv = rows["adv"].mean(1)  # [S, N]
    cross, in_sample = headroom(rows["adv"])
    labels = [f"set {x}" for i, x in enumerate(names) if i != base]
    data = [adv[:, i] for i in range(len(names)) if i != base] + [cross, in_sample]
    labels += ["headroom\n(cross-val.)", "headroom\n(in-sample)"]
    fig, ax = plt.subplots(figsize=(1.0 * len(data) + 2, 4))
    ax.boxplot(data, showmeans=True, whis=(5, 95), sym=".")
    ax.set_xticks(range(1, len(data) + 1), labels, fontsize=8)
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_ylabel(f"return from the branch − set {names[base]}'s")
    ax.set_title(
        f"one decision of each set on set {names[base]}'s routes ({len(adv)} states; "
        "whiskers 5-95 %, triangle: mean)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(rows: dict[str, np.ndarray], names: list[str], cfg: dict, gain: float = 50.0) -> str:
    """The markdown of :func:`main`: the setting, :func:`table`, and how concentrated the
    headroom is: the median state's, and the share of states where one set gains more than
    ``gain`` in every replicate (a gain that the crowd's noise does not explain)."""
    base = int(cfg["base_set"])
    cross, _ = headroom(rows["adv"])
    robust = rows["adv"].min(1).max(1) > gain  # [S]: some set gains > gain in every replicate
    return (
        f"Base set {names[base]} (sets {', '.join(names)}); one decision = {cfg['hold_steps']} "
        f"steps of a set, then the base set to the end; branch after {cfg['branch_at']} steps, "
        f"{cfg['envs']} envs each, {cfg['replicates']} crowd replicates, w = "
        f"{cfg['reward']['w']:g}, seed {cfg['seed']}. Advantage = G(set) − G(base), the "
        "undiscounted return from the branch; mean ± 95 % CI over states.\n\n"
        + table(rows, names, base)
        + f"\n\nThe median state's cross-validated headroom: {np.median(cross):+.1f}. States "
        f"where one set gains more than {gain:g} in every replicate: {int(robust.sum())} of "
        f"{robust.size}. Median steps of a route with the base set (branch + the base branch's "
        f"steps to the end): {np.median(rows['route_steps']):.0f}. States left out (a branch "
        f"not ended within {cfg['horizon']} steps): {int(rows['cut'].sum())}.\n"
    )


def check_config(cfg: dict) -> None:
    """Clear errors for settings the measurement cannot use."""
    if int(cfg["replicates"]) < 2:
        raise ValueError(f"config 'replicates': need >= 2, got {cfg['replicates']}")
    if not 1 <= int(cfg["hold_steps"]) < int(cfg["horizon"]):
        raise ValueError("config: need 1 <= hold_steps < horizon")
    if not cfg["branch_at"] or min(int(x) for x in cfg["branch_at"]) < 0:
        raise ValueError(f"config 'branch_at': need steps >= 0, got {cfg['branch_at']}")


@hydra.main(version_base=None, config_path="../conf", config_name="switching_headroom")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = absolute_paths(OmegaConf.to_container(cfg, resolve=True))
    check_config(c)
    names = list(parameter_sets_from_config(c["params"]).names)
    base = int(c["base_set"])
    if not 0 <= base < len(names):
        raise ValueError(f"config 'base_set': {base} is not a set index (sets {names})")
    parts = []
    for i, at in enumerate(tqdm(c["branch_at"], desc="branch points", disable=not c["progress"])):
        parts.append(branch(c, int(at), int(c["seed"]) + i))
    rows = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    text = report(rows, names, c)
    out = Path(HydraConfig.get().runtime.output_dir) / c["output"]
    out.write_text(text)
    np.savez(out.with_suffix(".npz"), **rows)
    plot(rows, names, base, out.with_suffix(".png"))
    print(text)


if __name__ == "__main__":
    main()
