# One summary of a pipeline multirun: training seeds as an axis (ptdrl/evaluation/sweep.py).
#   python experiments/pipeline.py -m ddqn.seed=0,1,2 reward.w=1,2     # 6 DDQN runs, 1 world model
#   python experiments/sweep_summary.py sweep=multirun/pipeline/<date> reference=PTDRL-8
sweep: ???                  # the multirun folder (jobs <sweep>/<n>/ with .hydra/ and pipeline.json),
                            # or a list of them, read as one sweep (a control and its ablations)
seed_keys: [ddqn.seed]      # overrides that make a job a seed of its configuration, not another one
reference: null             # a method name: every other method's difference from it (CIs across
                            # seeds and per route); null: no difference table
compare:                    # one method across configurations (an ablation table):
  method: null              #   e.g. PTDRL-8, or a shell pattern naming one method per job
                            #   (PTDRL-*: the tuner with 8 sets in one configuration and 4 in
                            #   another, params=ptdrl4); null: no such table
  reference: null           #   the configuration the others are compared with, by its name in
                            #   summary.md, or the key=value overrides only it has; null: the first
  w: null                   #   scored at this reward w (its reward_w<w> column); null: each job's own
output: null                # folder for summary.md and time_vs_distance.png; null: <sweep>/summary
skip_unfinished: false      # true: leave out the jobs without an evaluation (killed, or still
                            # running), listed in summary.md; false: such a job is an error

hydra:
  run:
    dir: outputs/sweep_summary/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
