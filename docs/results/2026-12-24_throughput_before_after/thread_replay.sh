#!/usr/bin/env bash
# Does the DDQN stage replay bit for bit on 1 and on 2 threads? Short runs (20,480 frames) of
# experiments/ddqn.py on a pipeline's world model, threads fixed (follow_load=false).
#   bash docs/results/2026-12-24_throughput_before_after/thread_replay.sh STAGES OUT [TREE]
# TREE: the checkout to run (default: this one). Runs fp32 and bf16 encoders on 2 and 1 threads
# into OUT/<precision>_t<threads>/; compare with thread_replay_compare.py.
set -euo pipefail
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
stages="$(cd "$1" && pwd)"
out="$2"
tree="${3:-$repo}"
mkdir -p "$out"
for precision in fp32 bf16; do
    for threads in 2 1; do
        (cd "$tree" && PYTHONPATH="$tree" "$repo/.venv/bin/python" experiments/ddqn.py \
            "inputs.vae=$(ls -d "$stages"/vae-* | head -1)" \
            "inputs.mdnrnn=$(ls -d "$stages"/mdnrnn-* | head -1)" \
            ddqn.total_frames=20000 ddqn.curve.every=0 ddqn.report.episodes=0 \
            ddqn.checkpoint_every=10000 ddqn.follow_load=false "ddqn.num_threads=$threads" \
            "tuner.encoder_precision=$precision" progress=false \
            hydra.run.dir="$out/${precision}_t$threads" >"$out/${precision}_t$threads.log" 2>&1)
        echo "${precision}_t$threads done"
    done
done
