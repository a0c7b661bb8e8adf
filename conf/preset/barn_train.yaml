# @package _global_
# Training on BARN (issue 19): the BARN preset (conf/preset/barn.yaml), the tuner trained on the
# training worlds and evaluated on the validation worlds of a folder of BARN worlds (world_N.yaml +
# .png + .json, e.g. ../shared/barn/). The split is a fixed rule on the natural order of the files
# (world_1, world_2, ..., world_299): file i is a validation world when i mod 5 is 0, a training
# world otherwise. The map group's own map (the APPLD classifier's routes and the greedy curve's)
# is the first training world; the baselines stage chooses on 25 training worlds.
#   python experiments/pipeline.py preset=barn_train barn_dir=/path/to/barn
# All envs drive one world at a time (map.pool): at the default DDQN budget (800k frames, 64 envs:
# 12,500 batch steps) the tuner sees 13 of the 200 training worlds, the collect stage 3. Fewer
# envs or more frames see more (ddqn.num_envs=16: 51); only the worlds a run drives are built.
defaults:
  - default              # the default run's learner (conf/preset/default.yaml: 800k frames, ...)
  - barn
  - _self_
barn_dir: ???
map:
  path: ${barn_dir}/world_2.yaml   # (file 1 of the natural order: a training world)
  pool:
    every: 1000          # batch steps per world (one 100 s BARN episode at 10 Hz)
    glob: ${barn_dir}/world_*.yaml
    split: {modulo: 5, keep: [1, 2, 3, 4]}
baselines:               # the best fixed set and the tuned oracle, chosen on 25 training worlds
  episodes: 1            # (no people: a BARN run is deterministic)
  maps:
    glob: ${barn_dir}/world_*.yaml
    split: {modulo: 10, keep: [1]}   # files 1, 11, 21, ...: training worlds (1 mod 5)
evaluate:
  episodes: 1            # no people: a BARN run is deterministic
  maps:
    glob: ${barn_dir}/world_*.yaml
    split: {modulo: 5, keep: [0]}
