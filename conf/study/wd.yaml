# @package _global_
# The w/d study of issue 18 (item 6) as one command: the reward's proximity weight w and distance
# d (conf/reward/default.yaml) swept with 2 training seeds each, 4 x 3 x 2 = 24 jobs. They share
# the world model, the APPLD classifier and, per (w, d), the baselines (stages_dir); every job
# trains its own tuner and is evaluated at its own w and d.
#   python experiments/pipeline.py -m +study=wd [hydra/launcher=joblib hydra.launcher.n_jobs=2]
#   python experiments/sweep_summary.py sweep=<its multirun folder> reference=PTDRL-8
# Cost at the default preset: 24 DDQN stages of ~36 core-minutes each on the project's 2-core VM
# (docs/results/2026-12-23_g998_800k: 3 side by side in 54 min), ~7 h there; on a cluster
# (hydra/launcher=submitit_slurm, README) the jobs run at once. Add overrides as usual, e.g.
# ddqn.seed=0,1,2 for 3 seeds (overrides on the command line replace these lists).
hydra:
  sweeper:
    params:
      reward.w: 0.5,1,2,4
      reward.d: 0.5,0.75,1.0
      ddqn.seed: 0,1
