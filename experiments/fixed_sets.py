"""Fixed-set baselines: hold each parameter set (default and 0..7) for whole episodes.

python experiments/fixed_sets.py                                   # 20 paired episodes per set
python experiments/fixed_sets.py episodes=3 max_steps=150 num_humans=5   # smoke run

Options (``conf/fixed_sets.yaml``): ``episodes`` (batch size of each set's NavEnv), ``seed``,
``max_steps``, ``num_humans``, ``w_values`` (proximity weights of the recomputed paper reward),
``output`` (folder under the Hydra run dir). One NavEnv per set, all with the same seed and batch
size, so env ``i`` of every set starts from the same route and crowd (paired episodes; checked at
reset). Only each env's first episode counts. Per episode: outcome, time, the paper's cumulative
reward ``sum_t |v_t| (-w if min_dist_t < d else 1) - v_max`` for every ``w``, the smallest
body-to-body gap to a human, the fraction of steps with ``min_dist < d`` and the mean speed.
Writes ``episodes.csv``, ``table.md`` and ``time_vs_reward.png`` and prints the table.
"""

from __future__ import annotations

import copy
import csv
import math
from pathlib import Path

import hydra
import matplotlib
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import get_original_cwd, to_absolute_path
from omegaconf import DictConfig, OmegaConf
from scipy import stats
from tqdm import tqdm

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.nav_env import NavEnv

matplotlib.use("Agg")
import matplotlib.pyplot as plt

OUTCOMES = ("success", "collision", "timeout")


@hydra.main(version_base=None, config_path="../conf", config_name="fixed_sets")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(1)
    c = OmegaConf.to_container(cfg, resolve=True)
    if c["map"].get("path"):
        c["map"]["path"] = to_absolute_path(c["map"]["path"])
    episodes, seed = int(c["episodes"]), int(c["seed"])
    w_values = [float(w) for w in c["w_values"]]
    if episodes < 1 or not w_values:
        raise ValueError("need episodes >= 1 and at least one value in w_values")
    out = Path(c["output"])
    if not out.is_absolute():  # relative to this run's Hydra output folder
        out = Path(HydraConfig.get().runtime.output_dir) / out
    out.mkdir(parents=True, exist_ok=True)

    base_dir = get_original_cwd()
    first = make_nav_env(c, batch_size=episodes, seed=seed, base_dir=base_dir)
    names = list(first.param_sets.names)
    order = sorted(range(len(names)), key=lambda i: (names[i] != "default", i))  # default first
    shared = {"occ_map": first.world.map, "fields": first.world.fields}
    print(
        f"{len(names)} sets, {episodes} paired episodes each (seed {seed}), "
        f"{c['crowd']['num_humans']} humans, max {c['env']['episode']['max_steps']} steps, "
        f"d = {first.reward_cfg.d} m, v_max = {first.v_max} m/s"
    )
    del first

    records: list[dict] = []
    reference: dict[str, torch.Tensor] | None = None
    for idx in order:
        set_cfg = copy.deepcopy(c)
        # The set in force at reset shapes the first cost-map: make it the held set too.
        set_cfg["env"]["episode"]["initial_set"] = idx
        env = make_nav_env(set_cfg, batch_size=episodes, seed=seed, base_dir=base_dir, **shared)
        recs, start = run_set(env, idx, w_values)
        if reference is None:
            reference = start
        for key, value in start.items():
            if not torch.equal(value, reference[key]):
                raise AssertionError(f"set {names[idx]}: episodes are not paired ({key} differs)")
        records += recs

    write_csv(records, w_values, out / "episodes.csv")
    table = markdown_table(records, [names[i] for i in order], w_values)
    (out / "table.md").write_text(table + "\n")
    plot(records, [names[i] for i in order], w_values[0], out / "time_vs_reward.png")
    print(table)
    print(f"wrote {out.resolve()}")


def run_set(env: NavEnv, idx: int, w_values: list[float]) -> tuple[list[dict], dict]:
    """Roll out every env's first episode with set ``idx`` held fixed; one record per env."""
    b, dev = env.batch_size[0], env.device
    name = env.param_sets.names[idx]
    rcfg, dt = env.reward_cfg, env.episode_cfg.dt
    check_w = float(rcfg.w)
    ws = sorted(set(w_values) | {check_w})
    td = env.reset()
    w = env.world
    start = {
        "robot_pos": w.robot.pos.clone(),
        "goal": w.goal.clone(),
        "humans": w.crowd.pos.clone(),
    }
    action = torch.full((b,), idx, dtype=torch.long, device=dev)
    active = torch.ones(b, dtype=torch.bool, device=dev)
    steps = torch.zeros(b, dtype=torch.long, device=dev)
    near = torch.zeros(b, dtype=torch.long, device=dev)
    failed = torch.zeros(b, dtype=torch.long, device=dev)
    speed_sum = torch.zeros(b, dtype=torch.float64, device=dev)
    step_reward_sum = torch.zeros(b, dtype=torch.float64, device=dev)
    reward_sum = {x: torch.zeros(b, dtype=torch.float64, device=dev) for x in ws}
    min_gap = torch.full((b,), math.inf, device=dev)
    outcome = ["running"] * b
    max_steps = env.episode_cfg.max_steps
    with tqdm(total=max_steps, desc=f"set {name:>7}", unit="step", leave=False) as bar:
        while bool(active.any()):
            td["action"] = action
            td = env.step(td)["next"]
            a = active
            speed = td["velocity"][:, 0].abs()
            min_dist = td["min_dist"][:, 0]
            close = min_dist < rcfg.d
            for x in ws:  # the paper's per-step reward, as NavEnv computes it
                r = speed * torch.where(close, -x, 1.0) - env.v_max
                reward_sum[x] += torch.where(a, r.double(), 0.0)
            step_reward_sum += torch.where(a, td["step_reward"][:, 0].double(), 0.0)
            speed_sum += torch.where(a, speed.double(), 0.0)
            steps += a.long()
            near += (a & close).long()
            failed += (a & td["planner_failed"][:, 0]).long()
            gap = w.nearest_human_distance()
            min_gap = torch.where(a, torch.minimum(min_gap, gap), min_gap)
            if not torch.equal(td["episode_step"][:, 0][a], steps[a]):
                raise AssertionError(f"set {name}: episode_step out of step with the count")
            done = td["done"][:, 0]
            for i in torch.nonzero(a & done).flatten().tolist():
                if bool(td["collision"][i]):
                    outcome[i] = "collision"
                elif bool(td["success"][i]):
                    outcome[i] = "success"
                else:
                    outcome[i] = "timeout"
            active = a & ~done
            bar.update(1)
            bar.set_postfix(running=int(active.sum()), refresh=False)
            if int(steps.max()) > max_steps:
                raise AssertionError(f"set {name}: episodes ran past max_steps {max_steps}")
    if not torch.allclose(reward_sum[check_w], step_reward_sum, rtol=1e-9, atol=1e-6):
        raise AssertionError(
            f"set {name}: recomputed reward (w={check_w}) differs from the sum of step_reward: "
            f"{reward_sum[check_w].tolist()} vs {step_reward_sum.tolist()}"
        )
    recs = []
    for i in range(b):
        n = int(steps[i])
        rec = {
            "set": name,
            "episode": i,
            "outcome": outcome[i],
            "steps": n,
            "time_s": n * dt,
            **{f"reward_w{x:g}": float(reward_sum[x][i]) for x in w_values},
            "min_human_dist": float(min_gap[i]),
            "near_frac": int(near[i]) / n,
            "mean_speed": float(speed_sum[i]) / n,
            "planner_fail_frac": int(failed[i]) / n,
        }
        recs.append(rec)
    return recs, start


def mean_ci(values: list[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its t-distribution confidence interval (nan where undefined)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    half = stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half)


def fmt(mean: float, half: float | None = None, digits: int = 1) -> str:
    if math.isnan(mean):
        return "—"
    if half is None:
        return f"{mean:.{digits}f}"
    if math.isnan(half):
        return f"{mean:.{digits}f} ± —"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def markdown_table(records: list[dict], names: list[str], w_values: list[float]) -> str:
    head = (
        ["set", "success", "collision", "timeout", "time of successes (s)"]
        + [f"reward (w={x:g})" for x in w_values]
        + ["min human dist (m, median)", "steps < d", "mean speed (m/s)"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for name in names:
        rs = [r for r in records if r["set"] == name]
        n = len(rs)
        rate = {o: sum(r["outcome"] == o for r in rs) / n for o in OUTCOMES}
        times = [r["time_s"] for r in rs if r["outcome"] == "success"]
        row = [name] + [f"{rate[o]:.2f}" for o in OUTCOMES] + [fmt(*mean_ci(times))]
        row += [fmt(*mean_ci([r[f"reward_w{x:g}"] for r in rs])) for x in w_values]
        gaps = [r["min_human_dist"] for r in rs]
        row += [
            fmt(float(np.median(gaps)), digits=2),
            fmt(float(np.mean([r["near_frac"] for r in rs])), digits=2),
            fmt(float(np.mean([r["mean_speed"] for r in rs])), digits=2),
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def write_csv(records: list[dict], w_values: list[float], path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)


def plot(records: list[dict], names: list[str], w: float, path: Path) -> None:
    """Per set: mean time of successful episodes vs. mean cumulative reward, 95% CIs."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    skipped = []
    for name in names:
        rs = [r for r in records if r["set"] == name]
        times = [r["time_s"] for r in rs if r["outcome"] == "success"]
        if not times:
            skipped.append(name)
            continue
        t, t_ci = mean_ci(times)
        g, g_ci = mean_ci([r[f"reward_w{w:g}"] for r in rs])
        ax.errorbar(
            t, g, xerr=np.nan_to_num(t_ci), yerr=np.nan_to_num(g_ci), fmt="o", capsize=3, label=name
        )
        ax.annotate(name, (t, g), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel("mean time of successful episodes (s)")
    ax.set_ylabel(f"mean cumulative reward (w={w:g})")
    title = "fixed parameter sets (95% CI)"
    if skipped:
        title += f"; no success: {', '.join(skipped)}"
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if len(names) > len(skipped):
        ax.legend(title="set", fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
