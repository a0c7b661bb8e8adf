#!/bin/bash
# The 1 Hz gamma-0.98 tuners beside Default and the best fixed set in the AWS hospital, 70 paired
# routes (seed 4321, 20 people), as docs/results/2026-12-24_decision_rate/eval_aws.sh:
#   eval_aws.sh ddqn   the Double-DQN trainings' best-curve weights (their last weights: that
#                      study's evaluation), into /tmp/runs/hz1best_aws (code at f8d3616)
#   eval_aws.sh dqn    the plain-DQN trainings, last and best-curve weights, into
#                      /tmp/runs/hz1dqn_aws (code at fcba1d2)
# Each run: <policy name>:<ddqn stage key>:<weights file>.
case "$1" in
  ddqn)
    OUT=/tmp/runs/hz1best_aws
    RUNS="g98best-s0:ad0478651994:best_curve.pt g98best-s1:4f741cb02189:best_curve.pt
          g98best-s2:823dcfa23e87:best_curve.pt" ;;
  dqn)
    OUT=/tmp/runs/hz1dqn_aws
    RUNS="dqn-last-s0:77764bdb2829:checkpoint.pt dqn-best-s0:77764bdb2829:best_curve.pt
          dqn-last-s1:0dce74b5fefd:checkpoint.pt dqn-best-s1:0dce74b5fefd:best_curve.pt
          dqn-last-s2:7c79e0d4af76:checkpoint.pt dqn-best-s2:7c79e0d4af76:best_curve.pt" ;;
  *) echo "usage: $0 ddqn|dqn" >&2; exit 2 ;;
esac
cd /work/main
S=/tmp/runs/g998/stages
P="["
for run in $RUNS; do
  IFS=: read -r name key file <<< "$run"
  P="$P{name: PTDRL-8-1Hz-$name, ddqn: $S/ddqn-$key/$file, vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8},"
done
P="${P%,}]"
mkdir -p $OUT
.venv/bin/python experiments/evaluate.py inputs.baselines=$S/baselines-814b90d7db38 \
  "evaluate.ptdrl=$P" 'evaluate.baselines=[default,best_fixed]' \
  reward.gamma=0.998 map=aws_hospital progress=false evaluate.plots.gif_method='' \
  hydra.run.dir=$OUT/eval > $OUT/eval.log 2>&1
echo "rc $?" >> $OUT/done
