# What the discounted objective makes optimal (issue 16, item 4): from the same states, the
# discounted return of driving a slow set for a few steps (then the fast set) against driving the
# fast set throughout, for several discounts; states near obstacles and away from them apart.
#   python experiments/slow_step_advantage.py [fast_set=1] [slow_set=4] [reward.w=2]
defaults:
  - nav
  - override params: all
  - _self_

envs: 32                   # paired envs per branch point (the NavEnv batch)
seed: 4321                 # routes and crowds
fast_set: 1                # the set driven before and after the detour (index into params.sets)
slow_set: 4                # the set of the detour
slow_steps: 10             # control steps of the detour (1 s at 10 Hz)
branch_at: [60, 160, 260]  # steps of the fast set before the branch (one fresh batch per value)
horizon: 2000              # steps after the branch at most (an env not done by then is left out)
gammas: [0.99, 0.995, 0.998, 0.999, 1.0]
output: slow_step_advantage.md   # under the Hydra run folder
progress: true

hydra:
  run:
    dir: outputs/slow_step_advantage/${now:%Y-%m-%d_%H-%M-%S}
