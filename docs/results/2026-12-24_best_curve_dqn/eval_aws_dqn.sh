#!/bin/bash
# The three 1 Hz gamma-0.98 plain-DQN tuners (last and best-curve weights) beside Default and the
# best fixed set in the AWS hospital, 70 paired routes (seed 4321, 20 people), as eval_aws.sh
cd /work/main  # (the code at fcba1d2)
S=/tmp/runs/g998/stages
P="["
for pair in "s0 77764bdb2829" "s1 0dce74b5fefd" "s2 7c79e0d4af76"; do
  set -- $pair
  for w in "last checkpoint.pt" "best best_curve.pt"; do
    set -- $1 $2 $w
    P="$P{name: PTDRL-8-1Hz-dqn-$3-$1, ddqn: $S/ddqn-$2/$4, vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8},"
  done
done
P="${P%,}]"
.venv/bin/python experiments/evaluate.py inputs.baselines=$S/baselines-814b90d7db38 \
  "evaluate.ptdrl=$P" 'evaluate.baselines=[default,best_fixed]' \
  reward.gamma=0.998 map=aws_hospital progress=false evaluate.plots.gif_method='' \
  hydra.run.dir=/tmp/runs/hz1dqn_aws/eval > /tmp/runs/hz1dqn_aws/eval.log 2>&1
echo "rc $?" >> /tmp/runs/hz1dqn_aws/done
