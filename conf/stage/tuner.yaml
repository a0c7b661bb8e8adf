# Stage settings of train_ddqn around the algorithm (conf/train_ddqn.yaml and the pipeline's
# `train_ddqn:` section; the algorithm itself is the `ddqn` group).
num_envs: 64           # parallel NavEnvs of the collector
logger: csv            # TorchRL logger: csv | tensorboard | "" (none)
report:                # after training: the greedy tuner vs a fixed baseline on paired routes
  episodes: 16         # routes (0: no report)
  seed: 1234           # route / crowd seed (training uses seed + 1, + 2, ...)
  baseline: default    # conf/params/<name>.yaml: the fixed set(s) to compare with
