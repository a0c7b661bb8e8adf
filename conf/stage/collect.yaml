# Stage collect (ptdrl/stages/collect.py), mounted as `collect:` by conf/collect.yaml and conf/pipeline.yaml.
total_frames: 36000       # control steps at 10 Hz: one hour of driving, as in the paper
batch_size: 16            # parallel envs
frames_per_batch: 1600    # rows written per collector batch
min_hold: 1               # a random set is held for U{min_hold..max_hold} steps
max_hold: 20
seed: 0
num_threads: 2            # torch intra-op threads (with follow_load: at most)
follow_load: true         # fewer threads while other processes keep cores busy (ptdrl/threads.py)
