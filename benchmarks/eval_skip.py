"""Wall time of the evaluation's rollouts with and without ``skip_finished`` (envs whose episode
ended leave the planner and the cost-map, ``NavEnv.skip_envs``), in alternating runs.

    python benchmarks/eval_skip.py [--families default appld_oracle random] [--episodes 70] [--rounds 3]
        [--threads 1] [hydra overrides of conf/evaluate.yaml]

Each round rolls out every method once with ``skip_finished`` off and once on (the order
alternates between rounds, so a slow phase of the machine hits both alike), on the evaluation's
paired routes (``evaluate.seed``, ``evaluate.episodes`` envs in one batch, the procedural
hospital by default). Prints every run's seconds, each method's median time off and on, the
median of the per-round ratios, the share of env-steps that belong to finished episodes, and
whether the records of the two runs are identical (they must be). A first, untimed rollout
compiles the env's kernels.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ptdrl.config import compose_config
from ptdrl.evaluation.protocol import build_env_and_policy, evaluation_setup
from ptdrl.evaluation.rollout import rollout_episodes
from ptdrl.stages.evaluate import build_methods, env_parameter_config


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--families",
        nargs="+",
        default=["default", "appld_oracle", "random"],
        help="evaluate.baselines families that need no trained input",
    )
    ap.add_argument("--episodes", type=int, default=None, help="default: evaluate.episodes")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of conf/evaluate.yaml")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = compose_config("evaluate", args.overrides)
    ev = cfg["evaluate"]
    cfg = dict(cfg) | {"params": env_parameter_config(ev)}  # (as the evaluation stage does)
    episodes = args.episodes or int(ev["episodes"])
    setup = evaluation_setup(cfg, episodes, int(ev["seed"]))
    specs = {m.name: m for m in build_methods(dict(ev) | {"baselines": args.families})}

    def run(name: str, skip: bool) -> tuple[float, list[dict]]:
        env, policy = build_env_and_policy(
            setup.cfg, specs[name], episodes, setup.seed, setup.occ, setup.fields
        )
        start = time.perf_counter()
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            records, _ = rollout_episodes(
                env, policy, name, ev["w_values"], progress=False, skip_finished=skip
            )
        seconds = time.perf_counter() - start
        env.close()
        print(f"  {name:12s} skip={skip!s:5s} {seconds:7.1f} s", flush=True)
        return seconds, records

    print("warm-up (compiles the env's kernels; not timed)", flush=True)
    run(next(iter(specs)), True)
    times = {(m, s): [] for m in list(specs) for s in (False, True)}
    same = {m: True for m in list(specs)}
    finished_share = {}
    for k in range(args.rounds):
        print(f"round {k + 1}/{args.rounds}", flush=True)
        for m in list(specs):
            out = {s: run(m, s) for s in ((False, True) if k % 2 == 0 else (True, False))}
            for s, (seconds, _) in out.items():
                times[(m, s)].append(seconds)
            same[m] &= out[True][1] == out[False][1]
            steps = [r["steps"] for r in out[False][1]]
            finished_share[m] = 1 - sum(steps) / (len(steps) * max(steps))
    print(f"\n{episodes} routes, seed {setup.seed}, {args.threads} thread(s), medians:")
    for m in list(specs):
        off, on = times[(m, False)], times[(m, True)]
        ratio = statistics.median(a / b for a, b in zip(off, on, strict=True))
        print(
            f"  {m:12s} off {statistics.median(off):6.1f} s  on {statistics.median(on):6.1f} s  "
            f"off/on {ratio:.2f}x  env-steps of finished episodes {finished_share[m]:.0%}  "
            f"records identical: {same[m]}"
        )


if __name__ == "__main__":
    main()
