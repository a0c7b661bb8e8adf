# @package _global_
# The default run: the best result we expect within about an hour on a 2-core machine.
# World model as the paper (36k frames); DDQN 800k frames over 64 envs with 1 update per 8 frames
# (100k updates of 128 transitions), ~35 min at the ~450 frames/s measured here.
ddqn:
  total_frames: 800000
  updates_per_frame: 0.125
