"""Throughput of NavEnv: one batched step with random parameter sets, for several batch sizes.

    python benchmarks/env_step.py [--batch 1 16 64 256] [--steps 100] [--threads 1] [--device cpu]
        [--rounds 1] [hydra overrides of conf/nav.yaml, e.g. crowd.num_humans=40 params=ptdrl4]

Each step is TorchRL's ``step_and_maybe_reset`` (``env.step`` + partial resets of the done envs)
with actions drawn uniformly over the sets (seeded). Prints the median ms per batched step of each
piece of ``NavEnv._step`` (timed by wrapping the calls it makes, on the env's own objects):

* ``dwa``: path in window cells + local goal + ``DWAPlanner.plan`` (trajectory sampling and scoring),
* ``world``: ``World.step`` (robot, crowd, collisions, lidar),
* ``costmap``: the rolling cost-map rebuild with the chosen inflation radius,
* ``obs``: ``NavEnv._observation`` (occupancy grid, contexts, ...),
* ``reset``: partial resets (mean per step: most steps reset nothing),
* ``rest``: the remainder (TorchRL step bookkeeping, progress, arrival, reward, re-plans),

and ``step`` (median of the whole) with env-steps/s = B / step. With ``--rounds R`` each batch
size is timed R times (a fresh env each time): medians over the rounds, and the range of
env-steps/s in the last column (this machine's speed drifts by tens of percent within minutes).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch
from common import batch_sweep_parser, sweep_setup, sync

import ptdrl.envs.nav_env as nav_env_module
from ptdrl.envs.factory import make_nav_env
from ptdrl.params import parameter_sets_from_config

PARTS = ("dwa", "world", "costmap", "obs")


def main() -> None:
    ap = batch_sweep_parser(__doc__, steps=100, config="nav")
    ap.add_argument("--warmup", type=int, default=10, help="untimed steps first")
    ap.add_argument("--seed", type=int, default=0, help="world and action seed")
    args = ap.parse_args()
    cfg, occ, fields, dev = sweep_setup(args, "nav")
    print(
        f"map {occ.name} {occ.shape}, {cfg['crowd']['num_humans']} humans/env, "
        f"{cfg['lidar']['num_beams']} beams, {len(parameter_sets_from_config(cfg['params']))} sets (random), "
        f"threads {args.threads}, device {dev}"
    )
    print(
        f"{'B':>5} {'dwa ms':>8} {'world ms':>9} {'costmap ms':>11} {'obs ms':>7} "
        f"{'reset ms':>9} {'rest ms':>8} {'step ms':>8} {'env-steps/s':>12}"
        + (f" {'range':>13}" if args.rounds > 1 else "")
    )
    for b in args.batch:
        rounds = [
            bench_batch(cfg, occ, fields, b, args.steps, args.warmup, dev, args.seed)
            for _ in range(args.rounds)
        ]
        med = {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}
        rates = [b / r["step"] * 1e3 for r in rounds]
        spread = f" {min(rates):>6.0f}-{max(rates):<6.0f}" if args.rounds > 1 else ""
        print(
            f"{b:>5} {med['dwa']:>8.2f} {med['world']:>9.2f} {med['costmap']:>11.2f} "
            f"{med['obs']:>7.2f} {med['reset']:>9.2f} {med['rest']:>8.2f} {med['step']:>8.2f} "
            f"{statistics.median(rates):>12.0f}{spread}"
        )


def bench_batch(
    cfg, occ, fields, b: int, steps: int, warmup: int, dev: torch.device, seed: int
) -> dict[str, float]:
    """Median ms per batched ``step_and_maybe_reset`` and of each piece of ``NavEnv._step``."""
    env = make_nav_env(cfg, batch_size=b, device=dev, seed=seed, occ_map=occ, fields=fields)
    current: dict[str, float] = {}
    in_reset = [False]  # calls made by _reset are counted in "reset", not in their own part

    def wrap(fn: Callable, key: str) -> Callable:
        def timed_fn(*args, **kwargs):
            if in_reset[0]:  # inside _reset: part of its time
                return fn(*args, **kwargs)
            in_reset[0] = key == "reset"
            sync(dev)
            t = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
                sync(dev)
            finally:
                in_reset[0] = False
            current[key] = current.get(key, 0.0) + time.perf_counter() - t
            return out

        return timed_fn

    # Instance attributes shadow the methods that NavEnv._step calls through ``self``.
    env.planner.plan = wrap(env.planner.plan, "dwa")
    env.world.step = wrap(env.world.step, "world")
    env._rebuild_costmap = wrap(env._rebuild_costmap, "costmap")
    env._observation = wrap(env._observation, "obs")
    env._reset = wrap(env._reset, "reset")
    originals = {name: getattr(nav_env_module, name) for name in ("local_goal", "path_in_window")}
    for name, fn in originals.items():  # the DWA's goal and path cells, in _step
        setattr(nav_env_module, name, wrap(fn, "dwa"))

    generator = torch.Generator().manual_seed(seed)
    n_sets = len(env.param_sets)
    samples: dict[str, list[float]] = {k: [] for k in (*PARTS, "reset", "rest", "step")}
    try:
        td = env.reset()
        for k in range(warmup + steps):
            td["action"] = torch.randint(0, n_sets, (b,), generator=generator).to(dev)
            current.clear()
            sync(dev)
            t = time.perf_counter()
            _, td = env.step_and_maybe_reset(td)
            sync(dev)
            total = time.perf_counter() - t
            if k < warmup:
                continue
            for key in (*PARTS, "reset"):
                samples[key].append(current.get(key, 0.0))
            samples["step"].append(total)
            samples["rest"].append(total - sum(current.values()))
    finally:
        for name, fn in originals.items():
            setattr(nav_env_module, name, fn)
    out = {k: statistics.median(v) * 1e3 for k, v in samples.items()}
    out["reset"] = statistics.fmean(samples["reset"]) * 1e3
    return out


if __name__ == "__main__":
    main()
