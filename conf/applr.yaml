# Stage applr: the APPLR-style continuous baseline (TD3) on NavEnv + the frozen world model.
#   python experiments/applr.py inputs.vae=RUN inputs.mdnrnn=RUN
#   python experiments/applr.py ... hydra.run.dir=<killed run>     # resumes from its checkpoint.pt
defaults:
  - nav
  - stage/applr@applr
  - _self_

applr:
  enabled: true        # (the stage's own entry point always trains)
inputs:
  vae: ???             # the vae stage's run folder (or its vae.pt)
  mdnrnn: ???          # the mdnrnn stage's run folder (or its mdnrnn.pt)
  baselines: null      # optional: the baselines stage's run folder (the learning curve's lines)
progress: true         # tqdm bars

hydra:
  job:
    name: applr         # the job log: <run folder>/applr.log (every stage logs through `logging`)
  run:
    dir: outputs/applr/${now:%Y-%m-%d_%H-%M-%S}
