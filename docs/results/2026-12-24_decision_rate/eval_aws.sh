#!/bin/bash
# The six 1 Hz policies (3 seeds x gamma 0.99 / 0.98 per decision) beside Default and the best
# fixed set in the AWS RoboMaker hospital, 70 paired routes (seed 4321, 20 people); world model,
# classifier and tuned baselines of the study (tuned in the training building). Run from the
# study's worktree (`git worktree add /tmp/wt_hz1 3ae4f3e`).
cd /tmp/wt_hz1; export PYTHONPATH=/tmp/wt_hz1
S=/tmp/runs/g998/stages
P="["
for pair in "g99-s0 a24434e753fe" "g99-s1 71ed96680fc8" "g99-s2 6557177c9f09" \
            "g98-s0 b53e566f35f4" "g98-s1 a825f2f8c1c9" "g98-s2 c3df2091a799"; do
  set -- $pair
  P="$P{name: PTDRL-8-1Hz-$1, ddqn: $S/ddqn-$2/checkpoint.pt, vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8},"
done
P="${P%,}]"
/work/main/.venv/bin/python experiments/evaluate.py inputs.baselines=$S/baselines-814b90d7db38 \
  "evaluate.ptdrl=$P" 'evaluate.baselines=[default,best_fixed]' \
  reward.gamma=0.998 map=aws_hospital progress=false evaluate.plots.gif_method='' \
  hydra.run.dir=/tmp/runs/hz1/eval_aws > /tmp/runs/hz1/eval_aws.log 2>&1
echo "rc $?" >> /tmp/runs/hz1/eval_aws.done
