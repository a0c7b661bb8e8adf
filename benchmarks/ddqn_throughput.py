"""Throughput of the DDQN stage: collector frames (NavEnv + world model + ε-greedy Q-policy) and
gradient updates (PER sample + Double-DQN loss + Adam + priority update), per frame.

    python benchmarks/ddqn_throughput.py [--batch 16 64] [--batches 8] [--updates-per-frame 0.125]
        [--threads 2] [--device cuda] [hydra overrides of conf/ddqn.yaml, e.g. crowd.num_humans=40]

The world model has the default sizes (ConvVAE 32-64-128-256 -> 32, MDN-RNN 256) with random
weights: its cost does not depend on the weights. Runs ``DDQNTrainer`` for ``--batches``
collector batches of ``B x 10`` frames after one warm-up batch (which also compiles, with
``ddqn.compile=true``), updates from the first batch on,
and prints the medians over batches of: collection ms per frame, update ms per update, and
frames/s including the updates.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import torch

from ptdrl.config import compose_config
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.modules.mdnrnn import MDNRNN
from ptdrl.modules.vae import ConvVAE
from ptdrl.modules.world_model import WorldModelTransform
from ptdrl.stages.ddqn import STAGE_KEYS
from ptdrl.stages.tuner_training import UNUSED_IN_TRAINING
from ptdrl.threads import use_threads
from ptdrl.training.ddqn import DDQNConfig, DDQNTrainer
from ptdrl.tuner.env import encoder_bf16, make_tuner_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--updates-per-frame", type=float, default=0.125)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default=None, help="env.device (default: the config's, cpu)")
    parser.add_argument(
        "--follow-load", action="store_true", help="ThreadGovernor (the stage's ddqn.follow_load)"
    )
    args, overrides = parser.parse_known_args()
    torch.set_num_threads(args.threads)
    device = [f"env.device={args.device}"] if args.device else []
    cfg = compose_config("ddqn", ["inputs.vae=unused", "inputs.mdnrnn=unused", *device, *overrides])
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    torch.manual_seed(0)
    vae, rnn = ConvVAE(), MDNRNN()
    compiled = bool(cfg["ddqn"]["compile"])
    precision = cfg["tuner"]["encoder_precision"]
    bf16 = encoder_bf16(precision, cfg["env"]["device"])
    world_model = WorldModelTransform(vae, rnn, vae.latent_dim, rnn.hidden, compiled, bf16)
    print(
        f"device {cfg['env']['device']}, {args.threads} threads, {cfg['crowd']['num_humans']} humans, "
        f"{args.updates_per_frame} updates/frame of {cfg['ddqn']['batch_size']} transitions, "
        f"ddqn.compile {compiled}, env.compile {cfg['env']['compile']}, "
        f"tuner.encoder_precision {precision} (bf16: {bf16})"
    )
    print("    B | collect ms/frame | update ms | frames/s (incl. updates) | collect-only frames/s")
    for b in args.batch:
        steps = 10
        algo = {k: v for k, v in cfg["ddqn"].items() if k not in STAGE_KEYS} | {
            "total_frames": b * steps * (args.batches + 1),
            "steps_per_batch": steps,
            "learning_starts": 0,
            "updates_per_frame": args.updates_per_frame,
            "checkpoint_every": 10**12,
        }

        def make_env(seed: int, b: int = b):
            return make_tuner_env(
                cfg, world_model, b, seed, occ, fields, drop_keys=UNUSED_IN_TRAINING
            )

        with tempfile.TemporaryDirectory() as tmp:
            use_threads(args.threads, args.follow_load, "benchmark")
            trainer = DDQNTrainer(
                make_env,
                DDQNConfig.from_mapping(algo),
                Path(tmp),
                logger="",
                progress=False,
            )
            history = trainer.train().history
        rows = history[1:]  # drop the warm-up batch
        frames = b * steps
        collect = statistics.median(r["collect_s"] for r in rows) / frames * 1e3
        done = [r["updates"] - p["updates"] for p, r in zip(history, rows, strict=False)]
        updates = [r["update_s"] / n for r, n in zip(rows, done, strict=True) if n > 0] or [0.0]
        fps = statistics.median(r["fps"] for r in rows)
        print(
            f"{b:5d} | {collect:16.2f} | {statistics.median(updates) * 1e3:9.2f} | "
            f"{fps:24.0f} | {1e3 / collect:21.0f}"
        )


if __name__ == "__main__":
    main()
