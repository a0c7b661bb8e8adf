#!/bin/bash
# Per configuration of the 1 Hz learner (5 of them, 3 seeds each, on the g998 world model), the
# ensemble of its 3 seeds (the greedy policy on their mean Q-values, evaluate.ptdrl[].ensemble),
# 70 paired routes (seed 4321, 20 people) beside Default, the best fixed set and the tuned oracle.
#   run.sh train   the training building, into /tmp/runs/ens/eval (code at 12051c1); the members'
#                  records: their own pipeline evaluations (ensemble_compare.py)
#   run.sh aws     the AWS hospital, into /tmp/runs/ens/eval_aws (code at 4f2aefe), with the
#                  dueling and uniform-replay members, whose AWS records did not exist (the others':
#                  docs/results/2026-12-24_decision_rate and 2026-12-24_best_curve_dqn)
# More arguments: Hydra overrides (e.g. evaluate.workers=1).
set -e
MODE=$1
shift
ARGS=("$@")
S=/tmp/runs/g998/stages
declare -A CONF=(
  [g99]="a24434e753fe 71ed96680fc8 6557177c9f09"
  [ddqn]="ad0478651994 4f741cb02189 823dcfa23e87"
  [dqn]="77764bdb2829 0dce74b5fefd 7c79e0d4af76"
  [duel]="cda27ca8bf23 3f695b2c4282 8266374afa12"
  [unif]="4f79eacb0ad4 c55665673b00 f667840a378e"
)
case "$MODE" in
  train) OUT=/tmp/runs/ens/eval; MEMBERS=""
         MAP=(inputs.appld=$S/appld-7468b5d180c9 inputs.baselines=$S/baselines-7f3ac22dde7f
              'evaluate.baselines=[default,best_fixed,tuned_oracle]') ;;
  aws)   OUT=/tmp/runs/ens/eval_aws; MEMBERS="duel unif"
         MAP=(map=aws_hospital inputs.baselines=$S/baselines-814b90d7db38
              'evaluate.baselines=[default,best_fixed]') ;;
  *) echo "usage: $0 train|aws [overrides]" >&2; exit 2 ;;
esac
common="vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8"
entries=""
for c in g99 ddqn dqn duel unif; do
  read -r k0 k1 k2 <<< "${CONF[$c]}"
  entries+="{name: $c-ens, ddqn: $S/ddqn-$k0/checkpoint.pt, ensemble: [$S/ddqn-$k1/checkpoint.pt, $S/ddqn-$k2/checkpoint.pt], $common},"
  if [[ " $MEMBERS " == *" $c "* ]]; then
    k=0
    for key in $k0 $k1 $k2; do
      entries+="{name: $c-s$k, ddqn: $S/ddqn-$key/checkpoint.pt, $common},"
      k=$((k + 1))
    done
  fi
done
cd "$(dirname "$0")/../../.."
exec .venv/bin/python experiments/evaluate.py inputs.vae=$S/vae-b4c2ade4e691 \
  inputs.mdnrnn=$S/mdnrnn-c682fd7760ef "${MAP[@]}" reward.gamma=0.998 tuner.decision_period=10 \
  "evaluate.ptdrl=[${entries%,}]" evaluate.plots.gif_method='' 'evaluate.plots.methods=[Default,ddqn-ens]' \
  progress=false hydra.run.dir=$OUT "${ARGS[@]}"
