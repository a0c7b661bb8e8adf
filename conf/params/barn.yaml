# Every set of the library and BARN's reference planner (barn_default, conf/param_sets.yaml): the
# rollout envs of the BARN preset's evaluation and baselines (conf/preset/barn.yaml).
file: null       # null: select from the library (see conf/params/user.yaml for a file of your own)
select: ["0", "1", "2", "3", "4", "5", "6", "7", "default", "barn_default"]   # set names, in action order
