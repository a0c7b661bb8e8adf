# PTDRL-4: sets 0-3 of the library (conf/param_sets.yaml), APPLD's four contexts.
file: null       # null: select from the library (see conf/params/user.yaml for a file of your own)
select: ["0", "1", "2", "3"]   # set names, in action order
