#!/usr/bin/env bash
# Issue 21 item 6: env-steps/s and DDQN frames/s before (9a27c34, the last commit before issue
# 21's work began: the layout refactor 54010f6 chose the encoder's precision from the CPU) and
# after (AFTER, default HEAD), in alternating runs on one machine.
#   bash docs/results/2026-12-24_throughput_before_after/run.sh [AFTER] [OUT]
# Writes OUT/env_b64.txt, OUT/env_b256.txt (benchmarks/env_step_paired.py: both checkouts in
# their own process at once, taking turns) and OUT/ddqn_<round>_<side>.txt
# (benchmarks/ddqn_throughput.py, 4 rounds of: before; after with tuner.encoder_precision=auto;
# after with fp32; on a CPU with native bf16, auto chooses bf16, so the last two are issue 21
# item 1's pair "where both exist").
set -euo pipefail
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
after="${1:-HEAD}"
out="${2:-/work/runs/before_after}"
py="$repo/.venv/bin/python"
mkdir -p "$out"
for side in before after; do
    rev=9a27c34
    [ "$side" = after ] && rev="$after"
    wt="$repo/../wt_$side"   # under /work: the checkouts' tests read ../shared
    [ -d "$wt" ] || git -C "$repo" worktree add --detach "$wt" "$rev"
done
before="$repo/../wt_before"
after_wt="$repo/../wt_after"
for b in 64 256; do
    [ -s "$out/env_b$b.txt" ] && continue   # (a rerun keeps what it has)
    "$py" "$repo/benchmarks/env_step_paired.py" "$before" "$after_wt" --batch "$b" --rounds 30 \
        | tee "$out/env_b$b.txt"
done
for round in 1 2 3 4; do
    for side in before after after_fp32; do
        wt="$repo/../wt_${side%_fp32}"
        extra=()
        [ "$side" = after_fp32 ] && extra=(tuner.encoder_precision=fp32)
        # (the overrides before --batch, which takes every number after it)
        (cd "$wt" && PYTHONPATH="$wt" "$py" benchmarks/ddqn_throughput.py "${extra[@]}" \
            --batch 64 2>"$out/ddqn_${round}_${side}.err" | tee "$out/ddqn_${round}_${side}.txt")
    done
done
