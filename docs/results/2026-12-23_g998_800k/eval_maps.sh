#!/bin/bash
# The 3 seeds' PTDRL-8 policies and every baseline in the AWS hospital and an unseen procedural
# building (map.seed=3), 70 paired routes each; world model, classifier and tuned baselines of the
# study (tuned in the training building).
cd /tmp/wt_study; export PYTHONPATH=/tmp/wt_study
S=/tmp/runs/g998/stages
P="["
for pair in "0 99b1a18b0e2a" "1 1f04f58cbeba" "2 f2dcf8f12016"; do
  set -- $pair
  P="$P{name: PTDRL-8-s$1, ddqn: $S/ddqn-$2/checkpoint.pt, vae: $S/vae-b4c2ade4e691/vae.pt, mdnrnn: $S/mdnrnn-c682fd7760ef/mdnrnn.pt, params: ptdrl8},"
done
P="${P%,}]"
for m in "map=aws_hospital" "map.seed=3"; do
  name=$(echo $m | tr '=.' '__')
  /work/main/.venv/bin/python experiments/evaluate.py inputs.appld=$S/appld-b95a529e5345 \
    inputs.baselines=$S/baselines-814b90d7db38 "evaluate.ptdrl=$P" \
    reward.gamma=0.998 $m progress=false evaluate.plots.gif_method='' \
    hydra.run.dir=/tmp/runs/g998/eval_$name > /tmp/runs/g998/eval_$name.log 2>&1
  echo "$m rc $?" >> /tmp/runs/g998/eval_maps.done
done
