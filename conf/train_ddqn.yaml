# Stage 4: the DDQN tuner on NavEnv + the frozen world model.
#   python experiments/train_ddqn.py vae=RUN/vae.pt mdnrnn=RUN/mdnrnn.pt
#   python experiments/train_ddqn.py ... hydra.run.dir=<that run> resume=true   # after a kill
defaults:
  - nav
  - ddqn: default
  - _self_

vae: ???               # checkpoint of stage 2 (ptdrl.modules.vae)
mdnrnn: ???            # checkpoint of stage 3 (ptdrl.modules.mdnrnn)
num_envs: 64           # parallel NavEnvs of the collector
resume: false          # continue the run in this folder from its checkpoint.pt
logger: csv            # TorchRL logger: csv | tensorboard | "" (none)
progress: true         # tqdm bar
num_threads: 2         # torch intra-op threads
report:                # after training: the greedy tuner vs a fixed baseline on paired routes
  episodes: 16         # routes (0: no report)
  seed: 1234           # route / crowd seed (training uses seed + 1, + 2, ...)
  baseline: default    # conf/params/<name>.yaml: the fixed set(s) to compare with
hydra:
  run:
    dir: outputs/train_ddqn/${now:%Y-%m-%d_%H-%M-%S}
