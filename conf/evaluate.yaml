# Stage evaluate: Default, APPLD (+ oracle), random, fixed sets and PTDRL on paired routes.
#   python experiments/evaluate.py inputs.appld=RUN inputs.ddqn=RUN inputs.vae=RUN inputs.mdnrnn=RUN
#   python experiments/evaluate.py ... map=aws_hospital evaluate.episodes=30
#   python experiments/evaluate.py 'evaluate.baselines=[default,appld_oracle]' evaluate.episodes=5
defaults:
  - nav
  - stage/evaluate@evaluate
  - _self_

inputs:               # all optional: PTDRL from ddqn (+ vae, mdnrnn), APPLD from appld, the
  vae: null           # best fixed set and the tuned oracle from baselines
  mdnrnn: null
  ddqn: null
  applr: null         # the applr stage's run folder (or its checkpoint.pt): the TD3 tuner "APPLR"
  appld: null
  baselines: null
progress: true         # tqdm bars

hydra:
  job:
    name: evaluate          # the job log: <run folder>/evaluate.log (every stage logs through `logging`)
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
