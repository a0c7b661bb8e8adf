"""Paired NavEnv step timing of two checkouts (e.g. a commit against main), robust to the VM's
speed drift: both envs live in their own process at once and take turns, ``--chunk`` steps each,
so slow phases of the machine hit both alike.

    git worktree add /tmp/base <commit>
    python benchmarks/env_step_paired.py /tmp/base . [--batch 64] [--rounds 30] [--chunk 10]
        [--threads 2] [hydra overrides of conf/nav.yaml, given to both]

Prints each side's median ms per ``step_and_maybe_reset`` (random parameter sets, seeded) and
env-steps/s, and the median over rounds of the per-round ratio B / A of the chunk medians. An
override that a checkout's config does not know (an option it predates) is dropped for that side.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

# The worker: builds the env in the checkout it runs in, then times chunks on request.
WORKER = r"""
import sys, time, torch
from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
batch, threads, overrides = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
torch.set_num_threads(threads)
try:
    cfg = compose_config("nav", overrides)
except Exception:  # an option this checkout predates
    known = []
    for o in overrides:
        try:
            compose_config("nav", [*known, o])
            known.append(o)
        except Exception:
            pass
    cfg = compose_config("nav", known)
env = make_nav_env(cfg, batch_size=batch, seed=0)
gen = torch.Generator().manual_seed(0)
n = len(env.param_sets)
td = env.reset()
def steps(k):
    global td
    out = []
    for _ in range(k):
        td["action"] = torch.randint(0, n, (batch,), generator=gen)
        t = time.perf_counter()
        _, td = env.step_and_maybe_reset(td)
        out.append(time.perf_counter() - t)
    return out
steps(10)  # warm-up (and compilation, where the checkout compiles)
print("ready", flush=True)
for line in sys.stdin:
    print(" ".join(f"{x:.6f}" for x in steps(int(line))), flush=True)
"""


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("a", type=Path, help="checkout A (the baseline)")
    ap.add_argument("b", type=Path, help="checkout B")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--chunk", type=int, default=10, help="steps per turn")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    procs = {}
    for name, path in (("A", args.a.resolve()), ("B", args.b.resolve())):
        procs[name] = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(args.batch), str(args.threads), *args.overrides],
            cwd=path,
            env=dict(os.environ, PYTHONPATH=str(path)),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
    for name, p in procs.items():
        if p.stdout.readline().strip() != "ready":
            raise SystemExit(f"checkout {name} failed to build its env")
    times = {k: [] for k in procs}
    chunks = {k: [] for k in procs}
    for _ in range(args.rounds):
        for k, p in procs.items():
            p.stdin.write(f"{args.chunk}\n")
            p.stdin.flush()
            ts = [float(x) for x in p.stdout.readline().split()]
            times[k] += ts
            chunks[k].append(statistics.median(ts))
    for p in procs.values():
        p.stdin.close()
        p.wait()
    for k, path in (("A", args.a), ("B", args.b)):
        ms = statistics.median(times[k]) * 1e3
        print(f"{k} ({path}): {ms:.2f} ms per step, {args.batch / ms * 1e3:.0f} env-steps/s")
    ratio = statistics.median(b / a for a, b in zip(chunks["A"], chunks["B"], strict=True))
    print(f"B / A step time, median over {args.rounds} rounds: {ratio:.3f}")


if __name__ == "__main__":
    main()
