#!/usr/bin/env bash
# The default evaluation (experiments/evaluate.py on one pipeline's stage folders) of several
# checkouts, timed in alternating runs on one machine (the order rotates every round).
#   bash docs/results/2026-12-25_eval_overheads/eval_trees.sh STAGES OUT ROUNDS NAME=TREE[,OVERRIDE...] ...
# STAGES: a pipeline's stages_dir (its appld-*, ddqn-*, vae-*, mdnrnn-*, baselines-* folders);
# TREE: a checkout (e.g. a git worktree) whose code runs, with this repository's .venv; the
# OVERRIDEs are Hydra overrides of that run (e.g. evaluate.workers=1). Writes OUT/<name>_<round>/
# (the stage's run folder: records.csv, ...), OUT/<name>_<round>.log and OUT/times.txt (wall
# seconds of each whole run, the process's start-up included).
set -euo pipefail
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
stages="$(cd "$1" && pwd)"
out="$2"
rounds="$3"
shift 3
py="$repo/.venv/bin/python"
one() { ls -d "$stages/$1"-* | head -1; }
inputs=(
    "inputs.appld=$(one appld)" "inputs.ddqn=$(one ddqn)" "inputs.vae=$(one vae)"
    "inputs.mdnrnn=$(one mdnrnn)" "inputs.baselines=$(one baselines)"
)
runs=("$@")
mkdir -p "$out"
for round in $(seq 1 "$rounds"); do
    n=${#runs[@]}
    for k in $(seq 0 $((n - 1))); do
        spec="${runs[$(((k + round - 1) % n))]}"
        name="${spec%%=*}"
        rest="${spec#*=}"
        IFS=',' read -r -a parts <<<"$rest"
        tree="${parts[0]}"
        extra=("${parts[@]:1}")
        start=$(date +%s.%N)
        (cd "$tree" && PYTHONPATH="$tree" "$py" experiments/evaluate.py "${inputs[@]}" \
            "${extra[@]}" progress=false hydra.run.dir="$out/${name}_$round" \
            >"$out/${name}_$round.log" 2>&1)
        end=$(date +%s.%N)
        awk -v n="${name}_$round" -v a="$start" -v b="$end" 'BEGIN { printf "%s %.1f\n", n, b - a }' \
            | tee -a "$out/times.txt"
    done
done
