# One summary of a pipeline multirun: training seeds as an axis (ptdrl/evaluation/sweep.py).
#   python experiments/pipeline.py -m ddqn.seed=0,1,2 reward.w=1,2     # 6 DDQN runs, 1 world model
#   python experiments/sweep_summary.py sweep=multirun/pipeline/<date> reference=PTDRL-8
sweep: ???                  # the multirun folder (jobs <sweep>/<n>/ with .hydra/ and pipeline.json)
seed_keys: [ddqn.seed]      # overrides that make a job a seed of its configuration, not another one
reference: null             # a method name: every other method's difference from it (CIs across
                            # seeds and per route); null: no difference table
output: null                # folder for summary.md and time_vs_distance.png; null: <sweep>/summary

hydra:
  run:
    dir: outputs/sweep_summary/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
