"""Trajectory fingerprint of the eager simulator: one SHA-1 per output key over a fixed rollout.

A refactor that claims "no behaviour change" prints the same digests before and after:

    python tools/fingerprint.py                  # 120 steps x 32 envs, seeded random set switching
    python tools/fingerprint.py --steps 60 --envs 8

The cost-map is hashed in the VAE's input unit (``costmap_to_unit``: float 0-1), so that its
digest does not depend on the observation's storage unit. The rollout runs eagerly
(``env.compile=false``) on one thread so that the digests are bit-exact.
"""

from __future__ import annotations

import argparse
import hashlib

import torch

from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
from ptdrl.modules.vae import costmap_to_unit

KEYS = ("costmap", "scan", "velocity", "context", "reward", "done", "cmd_vel")


def fingerprint(steps: int, envs: int, seed: int = 0) -> dict[str, str]:
    """SHA-1 (12 hex digits) per key of ``steps`` auto-resetting steps of ``envs`` envs."""
    torch.set_num_threads(1)
    cfg = compose_config("nav", ["params=ptdrl8", "env.compile=false"])
    env = make_nav_env(cfg, batch_size=envs, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    digests = {k: hashlib.sha1() for k in KEYS}
    td = env.reset()
    for _ in range(steps):
        td["action"] = torch.randint(0, len(env.param_sets), (envs,), generator=gen)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        for k in KEYS:
            if k in nxt.keys():
                value = nxt[k]
                if (
                    k == "costmap"
                ):  # hashed as the VAE reads it (0-1 float), comparable across units
                    value = costmap_to_unit(value)
                digests[k].update(value.contiguous().cpu().numpy().tobytes())
    return {k: d.hexdigest()[:12] for k, d in digests.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for key, digest in fingerprint(args.steps, args.envs, args.seed).items():
        print(f"{key:10s} {digest}")


if __name__ == "__main__":
    main()
