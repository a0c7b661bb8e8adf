# The Default baseline's set alone (conf/param_sets.yaml).
file: null       # null: select from the library (see conf/params/user.yaml for a file of your own)
select: ["default"]   # set names, in action order
