"""CPU against another device (issue 21, item 5): the same NavEnv trajectories to float tolerance.

    python benchmarks/device_agreement.py [--device cuda] [--batch 64] [--steps 300] [--tol 1e-3]
        [hydra overrides of conf/nav.yaml, e.g. env.compile=false]

Builds the env on ``cpu`` and on ``--device`` from one config and seed and drives both with the
same actions (random switching among the sets, drawn on the CPU), without resets. Prints, at a
few steps, the largest difference of the robots' positions, the crowds' positions and the lidar
ranges, and the share of envs whose robot is still within ``--tol`` m of its CPU twin. Float
rounding differs between devices, and a crowd amplifies it, so trajectories part in the end; the
figure to read is how long they agree. Exits 1 if any robot is more than ``--tol`` m from its twin
within the first ``--strict-steps`` steps.
"""

from __future__ import annotations

import argparse
import sys

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.policies.random_switch import RandomSwitchPolicy

REPORT_AT = (1, 10, 50, 100, 200, 300, 500, 1000)


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--tol", type=float, default=1e-3, help="m")
    ap.add_argument("--strict-steps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    if args.steps < 1 or args.batch < 1 or args.tol <= 0:
        ap.error("--steps and --batch must be >= 1 and --tol > 0")
    cfg = compose_config("nav", args.overrides)
    envs = {
        "ref": make_nav_env(cfg, args.batch, "cpu", args.seed),
        "other": make_nav_env(cfg, args.batch, args.device, args.seed),
    }
    policy = RandomSwitchPolicy(len(envs["ref"].param_sets), args.batch, 1, 20, args.seed)
    tds = {k: env.reset() for k, env in envs.items()}
    print(f"cpu against {args.device}: B = {args.batch}, {args.steps} steps, tol {args.tol} m")
    print(f"{'step':>6} {'robot m':>10} {'crowd m':>10} {'ranges m':>10} {'within tol':>11}")
    strict_ok = True
    for t in range(1, args.steps + 1):
        action = policy(tds["ref"].clone())["action"]
        for k, env in envs.items():
            tds[k]["action"] = action.to(env.device)
            tds[k] = env.step(tds[k])["next"]
        ref, other = envs["ref"].world, envs["other"].world
        robot = (other.robot.pos.cpu() - ref.robot.pos).norm(dim=-1)
        if t <= args.strict_steps and float(robot.max()) > args.tol:
            strict_ok = False
        if t in REPORT_AT or t == args.steps:
            crowd = (other.crowd.pos.cpu() - ref.crowd.pos).norm(dim=-1).max()
            ranges = (other.ranges.cpu() - ref.ranges).abs().max()
            within = float((robot <= args.tol).float().mean())
            print(
                f"{t:6d} {float(robot.max()):10.2e} {float(crowd):10.2e} {float(ranges):10.2e} "
                f"{within:11.2f}"
            )
    print(f"first {args.strict_steps} steps within {args.tol} m: {strict_ok}")
    return 0 if strict_ok else 1


if __name__ == "__main__":
    sys.exit(main())
