#!/bin/bash
# The three 1 Hz gamma-0.98 tuners' best-curve weights beside Default and the best fixed set in the
# AWS hospital, 70 paired routes (seed 4321, 20 people), as docs/results/2026-12-24_decision_rate/eval_aws.sh
cd /work/main  # (the code at f8d3616)
S=/tmp/runs/g998/stages
P="["
for pair in "s0 ad0478651994" "s1 4f741cb02189" "s2 823dcfa23e87"; do
  set -- $pair
  P="$P{name: PTDRL-8-1Hz-g98best-$1, ddqn: $S/ddqn-$2/best_curve.pt, vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8},"
done
P="${P%,}]"
.venv/bin/python experiments/evaluate.py inputs.baselines=$S/baselines-814b90d7db38 \
  "evaluate.ptdrl=$P" 'evaluate.baselines=[default,best_fixed]' \
  reward.gamma=0.998 map=aws_hospital progress=false evaluate.plots.gif_method='' \
  hydra.run.dir=/tmp/runs/hz1best_aws/eval > /tmp/runs/hz1best_aws/eval.log 2>&1
echo "rc $?" >> /tmp/runs/hz1best_aws/done
