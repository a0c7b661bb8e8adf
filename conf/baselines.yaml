# Stage baselines: the best fixed set and the tuned oracle, chosen on training routes.
#   python experiments/baselines.py                       # for reward.w = 1 (conf/reward/)
#   python experiments/baselines.py reward.w=2 baselines.episodes=20
defaults:
  - nav
  - stage/baselines@baselines
  - _self_

inputs: {}
progress: true         # tqdm bars

hydra:
  job:
    name: baselines          # the job log: <run folder>/baselines.log (every stage logs through `logging`)
  run:
    dir: outputs/baselines/${now:%Y-%m-%d_%H-%M-%S}
