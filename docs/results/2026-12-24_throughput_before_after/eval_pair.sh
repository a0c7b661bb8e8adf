#!/usr/bin/env bash
# Issue 21 item 4: the default evaluation (experiments/evaluate.py on one pipeline's stage
# folders) timed as it runs now (workers: auto, finished envs skipped) against the same code
# with one process (workers=1) and without skipping, in alternating runs on one machine.
#   bash docs/results/2026-12-24_throughput_before_after/eval_pair.sh STAGES [OUT] [ROUNDS]
# STAGES: a pipeline's stages_dir (its appld-*, ddqn-*, vae-*, mdnrnn-*, baselines-* folders).
# "noskip" runs a worktree ../wt_noskip of HEAD whose rollout_episodes defaults to
# skip_finished=False. Writes OUT/<name>_<round>/ (the stage's run folder: records.csv, ...),
# OUT/<name>_<round>.log and OUT/times.txt (wall seconds of each run).
set -euo pipefail
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
stages="$(cd "$1" && pwd)"
out="${2:-/work/runs/evalpair}"
rounds="${3:-2}"
py="$repo/.venv/bin/python"
noskip="$repo/../wt_noskip"
if [ ! -d "$noskip" ]; then
    git -C "$repo" worktree add --detach "$noskip" HEAD
    sed -i 's/    skip_finished: bool = True,/    skip_finished: bool = False,/' \
        "$noskip/ptdrl/evaluation/rollout.py"
fi
grep -q "skip_finished: bool = False" "$noskip/ptdrl/evaluation/rollout.py"
one() { ls -d "$stages/$1"-* | head -1; }
inputs=(
    "inputs.appld=$(one appld)" "inputs.ddqn=$(one ddqn)" "inputs.vae=$(one vae)"
    "inputs.mdnrnn=$(one mdnrnn)" "inputs.baselines=$(one baselines)"
)
mkdir -p "$out"
for round in $(seq 1 "$rounds"); do
    for name in after serial_noskip workers_noskip; do
        tree="$repo"
        extra=()
        case "$name" in
            serial_noskip) tree="$noskip"; extra=(evaluate.workers=1) ;;
            workers_noskip) tree="$noskip" ;;
        esac
        start=$(date +%s.%N)
        (cd "$tree" && PYTHONPATH="$tree" "$py" experiments/evaluate.py "${inputs[@]}" \
            "${extra[@]}" progress=false hydra.run.dir="$out/${name}_$round" \
            >"$out/${name}_$round.log" 2>&1)
        end=$(date +%s.%N)
        awk -v n="${name}_$round" -v a="$start" -v b="$end" 'BEGIN { printf "%s %.1f\n", n, b - a }' \
            | tee -a "$out/times.txt"
    done
done
