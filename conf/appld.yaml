# Stage appld: APPLD's lidar-scan -> context classifier (open, corridor, curve, obstacles),
# trained on the simulator's ground-truth context labels under random parameter switching.
#   python experiments/appld.py appld.total_frames=4000 crowd.num_humans=20 appld.train.epochs=15
defaults:
  - nav
  - stage/appld@appld
  - _self_

inputs: {}
progress: true         # tqdm bars

hydra:
  job:
    name: appld          # the job log: <run folder>/appld.log (every stage logs through `logging`)
  run:
    dir: outputs/appld/${now:%Y-%m-%d_%H-%M-%S}
