# Stage 4: the DDQN tuner on NavEnv + the frozen world model.
#   python experiments/train_ddqn.py vae=RUN/vae.pt mdnrnn=RUN/mdnrnn.pt
#   python experiments/train_ddqn.py ... hydra.run.dir=<that run> resume=true   # after a kill
defaults:
  - nav
  - ddqn: default
  - stage/tuner@_here_
  - _self_

vae: ???               # checkpoint of stage 2 (ptdrl.modules.vae)
mdnrnn: ???            # checkpoint of stage 3 (ptdrl.modules.mdnrnn)
resume: false          # continue the run in this folder from its checkpoint.pt
progress: true         # tqdm bar
num_threads: 2         # torch intra-op threads
hydra:
  run:
    dir: outputs/train_ddqn/${now:%Y-%m-%d_%H-%M-%S}
