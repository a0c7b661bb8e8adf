# Stage 1 of the world model: random parameter switching in the crowded hospital.
#   python experiments/collect.py                 # ~1 h of simulated driving (36,000 steps)
#   python experiments/collect.py preset=smoke    # a few hundred steps for CI
defaults:
  - nav
  - _self_

total_frames: 36000       # control steps at 10 Hz: one hour of driving, as in the paper
batch_size: 16            # parallel envs
frames_per_batch: 1600    # rows written per collector batch
min_hold: 1               # a random set is held for U{min_hold..max_hold} steps
max_hold: 20
seed: 0
output: ${hydra:runtime.output_dir}/dataset   # resumable: rerun with output=<same folder>
hydra:
  run:
    dir: outputs/collect/${now:%Y-%m-%d_%H-%M-%S}
