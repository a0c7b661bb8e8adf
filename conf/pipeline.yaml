# The whole method, one command: collect -> vae -> mdnrnn -> appld -> baselines -> ddqn -> applr ->
# evaluate (applr, the continuous TD3 baseline, only with applr.enabled=true).
#   python experiments/pipeline.py                      # the default preset (~30 min, 2 cores)
#   python experiments/pipeline.py preset=smoke         # end to end in a few minutes (CI)
#   python experiments/pipeline.py preset=paper         # the paper's scale (1e6 frames, 1 update/frame)
#   python experiments/pipeline.py -m reward.w=1,2 reward.d=0.5,0.75,1.0   # sweeps share the world model
# Stage outputs live in stages_dir/<stage>-<config hash>/ and are reused when their config (and
# the stages they read) are unchanged; the run folder links to them and holds pipeline.json.
defaults:
  - nav
  - stage/collect@collect       # each stage's section: conf/stage/<stage>.yaml (ptdrl/stages/)
  - stage/vae@vae
  - stage/mdnrnn@mdnrnn
  - stage/ddqn@ddqn
  - stage/applr@applr           # the APPLR-style continuous baseline (off: applr.enabled=true)
  - stage/appld@appld           # APPLD's context classifier
  - stage/baselines@baselines   # the best fixed set and the tuned oracle, on training routes
  - stage/evaluate@evaluate     # paired evaluation
  - _self_
  - preset: default

stages_dir: runs/stages     # relative to the launch directory
stage_lock:                 # concurrent jobs that need one stage: one computes it, the others wait
  heartbeat_s: 10           # the holder rewrites its lock this often ...
  stale_s: 120              # ... and a lock older than this (or whose pid on this host is dead) is
  poll_s: 1                 # taken over; waiters look this often
progress: true              # tqdm bars


hydra:
  run:
    dir: outputs/pipeline/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/pipeline/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}   # the overrides of each job: <subdir>/.hydra/overrides.yaml
