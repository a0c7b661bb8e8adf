# Stage ddqn: the DDQN tuner on NavEnv + the frozen world model.
#   python experiments/ddqn.py inputs.vae=RUN inputs.mdnrnn=RUN
#   python experiments/ddqn.py ... hydra.run.dir=<killed run>     # resumes from its checkpoint.pt
defaults:
  - nav
  - stage/ddqn@ddqn
  - _self_

inputs:
  vae: ???             # the vae stage's run folder (or its vae.pt)
  mdnrnn: ???          # the mdnrnn stage's run folder (or its mdnrnn.pt)
  baselines: null      # optional: the baselines stage's run folder (the learning curve's lines)
progress: true         # tqdm bars

hydra:
  job:
    name: ddqn          # the job log: <run folder>/ddqn.log (every stage logs through `logging`)
  run:
    dir: outputs/ddqn/${now:%Y-%m-%d_%H-%M-%S}
