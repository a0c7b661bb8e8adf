# Evaluation: Default, APPLD (+ oracle), random, fixed sets and PTDRL on paired routes.
#   python experiments/evaluate.py classifier=RUN/context_classifier.pt \
#       'ptdrl=[{name: PTDRL-8, ddqn: RUN/checkpoint.pt, vae: RUN/vae.pt, mdnrnn: RUN/mdnrnn.pt, params: ptdrl8}]'
#   python experiments/evaluate.py ... map=aws_hospital            # any map, routes sampled there
# Writes results.md (outcomes, the paper's Table II per w, paired differences, set usage per
# context), records.csv / results.json, value_function_w*.png, trajectories.png, episode.gif.
defaults:
  - nav
  - stage/evaluate@_here_
  - _self_

classifier: null         # APPLD context classifier checkpoint (null: no APPLD, no classifier attribution)
ptdrl: []                # PTDRL policies: {name, ddqn, vae, mdnrnn, params (the conf/params file it
                         # was trained with; or sets: [names])}. The envs' sets are env_params.
hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
