# Stage appld (ptdrl/stages/appld.py), mounted as `appld:` by conf/appld.yaml and conf/pipeline.yaml.
total_frames: 8000     # labelled control steps to collect (10 Hz: ~13 min of driving)
batch_size: 16         # parallel envs during collection
min_hold: 1            # the collection policy holds a random set for U{min_hold..max_hold} steps
max_hold: 20
seed: 0                # envs and collection policy
num_threads: 2         # torch intra-op threads (with follow_load: at most)
follow_load: true      # fewer threads while other processes keep cores busy (ptdrl/threads.py)
model:                 # ptdrl.modules.context_classifier.ContextClassifier (inputs: lidar.num_beams)
  hidden: [128, 32]    # the reference: 720 -> 128 -> 32 -> 4 on a 720-beam lidar; ours 360 -> ...
train:
  epochs: 30
  batch_size: 256      # scans per Adam step
  lr: 1.0e-3           # Adam
  val_fraction: 0.2    # held-out fraction of the episode ids (seeded; no episode in both sets)
  class_weighted: true # cross-entropy weighted by inverse class frequency (open/obstacles dominate)
  seed: 0              # model init, shuffling, split
