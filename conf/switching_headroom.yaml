# How much can switching sets gain at all (issue 16, item 4)? From states on the base set's own
# routes, one decision of every set (hold_steps control steps), then the base set to the end:
# the advantage of each set over the base, in the evaluation's metric (undiscounted return).
#   python experiments/switching_headroom.py [base_set=1] [reward.w=2] [params=ptdrl4]
defaults:
  - nav
  - override params: ptdrl8     # the tuner's actions (sets 0-7)
  - _self_

envs: 32                   # paired envs per branch point (the NavEnv batch)
seed: 4321                 # routes and crowds (branch point i: seed + i)
base_set: 1                # index into params.sets: the best fixed set of the baselines stage
hold_steps: 10             # control steps of the one decision (1 s at 10 Hz, a 1 Hz tuner's)
branch_at: [30, 130, 230, 330]   # base-set steps before the branch (one fresh batch per value)
replicates: 2              # crowd noise streams after the branch (>= 2: the cross-validated headroom)
horizon: 1500              # steps after the branch at most (an env not done by then is left out)
output: switching_headroom.md   # under the Hydra run folder
progress: true

hydra:
  run:
    dir: outputs/switching_headroom/${now:%Y-%m-%d_%H-%M-%S}
