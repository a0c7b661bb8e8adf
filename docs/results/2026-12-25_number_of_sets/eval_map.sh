#!/bin/bash
# The nine tuners of the number-of-sets sweep (PTDRL-2, -4, -8 x seeds 0-2, each with the world
# model of its own job) beside Default and the best fixed set in another building: 70 paired
# routes (seed 4321, 20 people), the best fixed set tuned in the training building. Run from the
# study's worktree:
#   bash eval_map.sh <multirun folder> <output folder>                      # the AWS hospital
#   bash eval_map.sh <multirun folder> <output folder> map=hospital map.seed=3   # unseen building
set -euo pipefail
SWEEP=$1 OUT=$2
shift 2
MAP=("$@")
[ ${#MAP[@]} -gt 0 ] || MAP=(map=aws_hospital)
P="["
for job in "$SWEEP"/[0-9]*; do
  params=$(sed -n 's/^- params=//p' "$job/.hydra/overrides.yaml")
  seed=$(sed -n 's/^- ddqn.seed=//p' "$job/.hydra/overrides.yaml")
  n=${params#ptdrl}
  P="$P{name: PTDRL-$n-s$seed, ddqn: $(readlink -f "$job/ddqn")/checkpoint.pt,"
  P="$P vae: $(readlink -f "$job/vae")/vae.pt, mdnrnn: $(readlink -f "$job/mdnrnn")/mdnrnn.pt, params: $params},"
done
P="${P%,}]"
baselines=$(readlink -f "$SWEEP/0/baselines")
python experiments/evaluate.py inputs.baselines="$baselines" "evaluate.ptdrl=$P" \
  'evaluate.baselines=[default,best_fixed]' "${MAP[@]}" progress=false \
  evaluate.plots.gif_method='' hydra.run.dir="$OUT"
