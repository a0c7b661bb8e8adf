# Stage collect: random parameter switching in the crowded hospital -> <run>/dataset.
#   python experiments/collect.py                        # ~1 h of simulated driving (36,000 steps)
#   python experiments/collect.py collect.total_frames=2000 crowd.num_humans=5
#   python experiments/collect.py hydra.run.dir=<killed run>   # resumes the collection
defaults:
  - nav
  - stage/collect@collect
  - _self_

inputs: {}
progress: true         # tqdm bars

hydra:
  job:
    name: collect          # the job log: <run folder>/collect.log (every stage logs through `logging`)
  run:
    dir: outputs/collect/${now:%Y-%m-%d_%H-%M-%S}
