# PTDRL-2 (the number-of-sets ablation): APPLD's open-space set (0, the fastest of sets 0-3) and its
# corridor set (3, the slowest): the speed-for-caution trade alone. (No 12-set option: the paper
# defines 4 and 8 sets, and 4 invented ones would make a result about them.)
file: null       # null: select from the library (see conf/params/user.yaml for a file of your own)
select: ["0", "3"]   # set names, in action order
