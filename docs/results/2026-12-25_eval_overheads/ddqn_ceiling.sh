#!/usr/bin/env bash
# Issue 21 item 2: the DDQN stage's frames/s with its updates and its collection alone
# (benchmarks/ddqn_throughput.py, B = 64, the default 0.125 updates per frame), on 1 and on 2
# torch threads in alternating runs.
#   bash docs/results/2026-12-25_eval_overheads/ddqn_ceiling.sh [ROUNDS] > OUT
set -euo pipefail
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
rounds="${1:-3}"
cd "$repo"
for round in $(seq 1 "$rounds"); do
    for threads in 1 2; do
        .venv/bin/python benchmarks/ddqn_throughput.py --batch 64 --batches 8 \
            --updates-per-frame 0.125 --threads "$threads" 2>/dev/null \
            | grep -E "^ +64 \|" | sed "s/^/round $round threads $threads /"
    done
done
