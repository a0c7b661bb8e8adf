#!/bin/bash
# The tuners of the generalisation sweep (+study=generalisation: 4 and 16 buildings x seeds 0-2,
# each with the world model of its own pool) beside Default and the best fixed set in a building
# that no pool holds: 70 paired routes (seed 4321, 20 people), the best fixed set tuned in the
# training building (building 0). Run from the study's worktree:
#   bash eval_map.sh <multirun folder> <output folder>                          # the AWS hospital
#   bash eval_map.sh <multirun folder> <output folder> map=hospital map.seed=3   # unseen building
# Tuners are named PTDRL-8-b<buildings>-s<seed>.
set -euo pipefail
SWEEP=$1 OUT=$2
shift 2
MAP=("$@")
[ ${#MAP[@]} -gt 0 ] || MAP=(map=aws_hospital)
P="["
for job in "$SWEEP"/[0-9]*; do
  seed=$(sed -n 's/^- ddqn.seed=//p' "$job/.hydra/overrides.yaml")
  n=$(grep '^- map.pool=' "$job/.hydra/overrides.yaml" | grep -o 'seed:' | wc -l)
  P="$P{name: PTDRL-8-b$n-s$seed, ddqn: $(readlink -f "$job/ddqn")/checkpoint.pt,"
  P="$P vae: $(readlink -f "$job/vae")/vae.pt, mdnrnn: $(readlink -f "$job/mdnrnn")/mdnrnn.pt, params: ptdrl8},"
done
P="${P%,}]"
baselines=$(readlink -f "$SWEEP/0/baselines")
python experiments/evaluate.py inputs.baselines="$baselines" "evaluate.ptdrl=$P" \
  'evaluate.baselines=[default,best_fixed]' "${MAP[@]}" progress=false \
  evaluate.plots.gif_method='' hydra.run.dir="$OUT"
