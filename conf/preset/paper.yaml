# @package _global_
# The paper's scale: 1e6 DDQN frames with one update per frame (the reference trained a single
# env, one update per step), target copied every 1000 updates, ε decayed per episode as the
# reference code (0.01 + 0.99 exp(-episode / 500)). Hours on 2 cores.
ddqn:
  total_frames: 1000000
  updates_per_frame: 1.0
  hard_update_interval: 1000
  exploration:
    kind: exp_episodes
    start: 1.0
    end: 0.01
    decay: 500
