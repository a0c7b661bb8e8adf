# @package _global_
# BARN (../shared/barn/README.md): a Jackal (conf/robot/jackal.yaml) crosses one BARN world from
# its fixed start to its goal (conf/map/barn.yaml: the route, 1 m tolerance and 100 s limit come
# from the world's sidecar), no people; the Default method drives the challenge's reference
# planner parameters (barn_default, conf/param_sets.yaml). Give the world:
#   python experiments/evaluate.py +preset=barn map.path=/path/to/barn/world_1.yaml
#   python experiments/pipeline.py 'preset=[default,barn]' map.path=...
# (the pipeline has a preset group whose `default` is the default run's learner: `preset=barn`
# alone would replace it with conf/stage/ddqn.yaml's 300k-frame learner; preset=barn_train
# includes both)
defaults:
  - override /map: barn
  - override /robot: jackal
  - _self_
crowd:
  num_humans: 0
dwa:
  # The challenge's planner window (Daffan/the-barn-challenge, jackal_helper/configs/params/
  # base_local_planner_params.yaml: TrajectoryPlannerROS acc_lim_x 10.0, acc_lim_theta 20.0);
  # the robot itself accelerates at the Jackal's limits (conf/robot/jackal.yaml).
  acc_lim_x: 10.0
  acc_lim_theta: 20.0
baselines:                 # (the best fixed set and the tuned oracle: BARN's Default is a candidate)
  env_params: barn         # conf/params/barn.yaml: the library's 0-7 and default, and BARN's
  sets: [barn_default, "0", "1", "2", "3", "4", "5", "6", "7"]
evaluate:
  default_set: barn_default
  env_params: barn
