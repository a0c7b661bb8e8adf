"""Random play with every step checked (issue 20, item 4): NavEnv with random set switching and
auto-reset on each map, :class:`ptdrl.envs.invariants.StepInvariants` after every step.

    python benchmarks/invariants.py [--envs 64] [--steps 1600] [--maps hospital aws_hospital]
        [--threads 1] [--seed 0] [hydra overrides of conf/nav.yaml]

The defaults give 64 x 1,600 = 102,400 env-steps per map, 204,800 over the two (20 humans, the
conf/nav.yaml default). Prints, per map, the violations of each invariant (env-steps; the
``observation`` column counts (step, key) pairs), the first violating step, env-steps/s, and
the episodes that ended (and in a collision) on the way.
Exits with status 1 if anything was violated.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import torch
from tqdm import tqdm

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.invariants import INVARIANTS, random_play


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=1600, help="steps of the batch, per map")
    ap.add_argument("--maps", nargs="+", default=["hospital", "aws_hospital"], help="map options")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of conf/nav.yaml")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    head = f"{'map':<14}" + "".join(f"{name:>21}" for name in INVARIANTS)
    rows, failed = [], False
    for name in args.maps:
        cfg = compose_config("nav", [f"map={name}", *args.overrides])
        env = make_nav_env(cfg, batch_size=args.envs, seed=args.seed)
        with tqdm(total=args.steps, desc=name, unit="step", file=sys.stderr) as bar:
            t0 = time.perf_counter()
            checker = random_play(env, args.steps, args.seed, on_step=lambda _: bar.update())
            wall = time.perf_counter() - t0
        report = checker.report()
        failed |= any(report["violations"].values())
        rows.append((name, report, wall))
        print(json.dumps({"map": name, **report, "wall_s": round(wall, 1)}), flush=True)
    print(
        f"\n{args.envs} envs, {args.steps} steps per map, {cfg['crowd']['num_humans']} humans, "
        f"seed {args.seed}\n{head}{'env-steps':>11}{'env-steps/s':>13}{'episodes':>10}{'collisions':>11}"
    )
    for name, report, wall in rows:
        cells = "".join(
            f"{report['violations'][k]:>14} (t={report['first_step'].get(k, '-')!s:>4})"
            for k in INVARIANTS
        )
        print(
            f"{name:<14}{cells}{report['env_steps']:>11}{report['env_steps'] / wall:>13.0f}"
            f"{report['episodes']:>10}{report['collisions']:>11}"
        )
    print(f"total env-steps: {sum(r['env_steps'] for _, r, _ in rows)}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
