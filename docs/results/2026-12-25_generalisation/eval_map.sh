#!/bin/bash
# The 8-set tuners of one or more sweeps beside Default and the best fixed set, in a building
# that no pool holds: 70 paired routes (seed 4321, 20 people), the best fixed set tuned in the
# training building (building 0). Each tuner drives with the world model of its own job. Run from
# the study's worktree:
#   bash eval_map.sh <output folder> <multirun folder>... [-- <map overrides>]
#   bash eval_map.sh out /work/runs/gen/multirun                               # the AWS hospital
#   bash eval_map.sh out /work/runs/gen/multirun -- map=hospital map.seed=3    # unseen building
# Tuners are named PTDRL-8-b<buildings>-s<seed> (buildings: the maps of the job's map.pool, 1
# without one); jobs with another params option than ptdrl8 are left out.
set -euo pipefail
OUT=$1
shift
SWEEPS=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do SWEEPS+=("$1"); shift; done
[ $# -gt 0 ] && shift
MAP=("$@")
[ ${#MAP[@]} -gt 0 ] || MAP=(map=aws_hospital)
P="["
for sweep in "${SWEEPS[@]}"; do
  for job in "$sweep"/[0-9]*; do
    o="$job/.hydra/overrides.yaml"
    params=$(sed -n 's/^- params=//p' "$o")
    [ -z "$params" ] || [ "$params" = ptdrl8 ] || continue
    seed=$(sed -n 's/^- ddqn.seed=//p' "$o")
    n=$(grep '^- map.pool=' "$o" | grep -o 'seed:' | wc -l || true)
    [ "$n" -gt 0 ] || n=1
    P="$P{name: PTDRL-8-b$n-s$seed, ddqn: $(readlink -f "$job/ddqn")/checkpoint.pt,"
    P="$P vae: $(readlink -f "$job/vae")/vae.pt, mdnrnn: $(readlink -f "$job/mdnrnn")/mdnrnn.pt, params: ptdrl8},"
  done
done
P="${P%,}]"
baselines=$(readlink -f "${SWEEPS[0]}/0/baselines")
python experiments/evaluate.py inputs.baselines="$baselines" "evaluate.ptdrl=$P" \
  'evaluate.baselines=[default,best_fixed]' "${MAP[@]}" progress=false \
  evaluate.plots.gif_method='' hydra.run.dir="$OUT"
