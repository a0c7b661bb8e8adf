# Stage 1 of the world model: random parameter switching in the crowded hospital.
#   python experiments/collect.py                 # ~1 h of simulated driving (36,000 steps)
#   python experiments/collect.py total_frames=2000 crowd.num_humans=5 output=runs/small
defaults:
  - nav
  - stage/collect@_here_
  - _self_

output: ${hydra:runtime.output_dir}/dataset   # resumable: rerun with output=<same folder>
hydra:
  run:
    dir: outputs/collect/${now:%Y-%m-%d_%H-%M-%S}
