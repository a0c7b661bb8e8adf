# Every set of the library (conf/param_sets.yaml): 0-7 and default (the fixed-set baselines and
# the evaluation env).
file: null       # null: select from the library (see conf/params/user.yaml for a file of your own)
select: ["0", "1", "2", "3", "4", "5", "6", "7", "default"]   # set names, in action order
