#!/bin/bash
# The 3 seeds' w = 2 PTDRL-8 policies and every baseline in the AWS hospital, 70 paired routes;
# world model, classifier and the w = 2 tuned baselines of the study (tuned in the training building).
cd /work/main
S=/tmp/runs/g998/stages
P="["
for pair in "0 8eb27a7e0fdf" "1 09a57b2238ab" "2 e5d9d84ce5e9"; do
  set -- $pair
  P="$P{name: PTDRL-8-s$1, ddqn: $S/ddqn-$2/checkpoint.pt, vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8},"
done
P="${P%,}]"
.venv/bin/python experiments/evaluate.py inputs.appld=$S/appld-b95a529e5345 \
  inputs.baselines=$S/baselines-5183f758db1a "evaluate.ptdrl=$P" \
  reward.gamma=0.998 reward.w=2 map=aws_hospital progress=false evaluate.plots.gif_method='' \
  hydra.run.dir=/tmp/runs/w2/eval_aws_hospital > /tmp/runs/w2/eval_aws_hospital.log 2>&1
echo "rc $?" >> /tmp/runs/w2/eval_aws_hospital.log
