# @package _global_
# The default run: the best result we expect within about an hour on a 2-core machine.
# World model as the paper (36k frames of random switching). DDQN: 800k frames over 64 envs with
# one update of 128 transitions per 8 frames (100k updates), ε decaying per frame (1/e every 100k
# frames). Chosen when collection cost ~1.4 ms a frame and an update ~5 ms (~30 min of DDQN);
# now ~0.6 ms and ~2.5 ms compiled (~13 min, docs/results/2026-12-14_compiled_sim). More
# frames buy more episodes (each env finishes one every ~1000 steps), which a 300k-frame trial
# showed to be the scarce thing (292 episodes); a 1e6-frame run was not better
# (docs/results/2026-12-13_ddqn_1e6_throughput).
ddqn:
  total_frames: 800000
  updates_per_frame: 0.125
  exploration:
    kind: exp_frames
    start: 1.0
    end: 0.01
    decay: 100000
