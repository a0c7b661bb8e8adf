# @package _global_
# End to end in a few minutes (CI): few humans, short episodes, tiny stages.
crowd:
  num_humans: 4
env:
  compile: false       # the simulator runs eagerly: compiling would outlast this tiny run
  episode:
    max_steps: 150
collect:
  total_frames: 480
  batch_size: 4
  frames_per_batch: 240
vae:
  smoke: true
mdnrnn:
  train:
    max_steps: 40
    eval_every: 20
    batch_size: 8
    seq_len: 16
ddqn:
  total_frames: 1600
  learning_starts: 400
  updates_per_frame: 0.05
  batch_size: 32
  buffer_capacity: 2000
  checkpoint_every: 800
  compile: false       # compiling (~20 s) would outlast this tiny run (tests check the compiled step)
  num_envs: 8
  report:
    episodes: 2
  curve:
    every: 800
    episodes: 2
appld:
  total_frames: 240
  batch_size: 4
  train:
    epochs: 2
baselines:
  episodes: 2
  sets: [default, "0", "3"]
  candidates_per_context: 2
  max_passes: 1
evaluate:
  episodes: 2
  baselines: [default, appld, appld_oracle, best_fixed, tuned_oracle]
  plots:
    trajectory_episodes: [0]
    gif_max_frames: 20
