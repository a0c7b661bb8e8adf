# PTDRL-8: sets 0-7 of the library (conf/param_sets.yaml).
file: null       # null: select from the library (see conf/params/user.yaml for a file of your own)
select: ["0", "1", "2", "3", "4", "5", "6", "7"]   # set names, in action order
