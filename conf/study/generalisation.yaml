# @package _global_
# The generalisation curve of issue 18 (item 8) as one command: tuners trained on 1, 4 and 16
# procedural buildings, 3 training seeds each, 3 x 3 = 9 jobs. The buildings of a pool are driven
# at once (map.pool.every: spread, ptdrl/envs/world/spread.py: env i of a batch in building
# i mod N), by the collect and DDQN stages; each pool has its own world model (collect, VAE,
# MDN-RNN: map is a world group), shared by its seeds through stages_dir. Building 3 is in no
# pool: with the AWS hospital it is the unseen building to evaluate in, e.g.
#   python experiments/evaluate.py map=hospital map.seed=3 "evaluate.ptdrl=[...]" (README)
# Every job's own evaluation drives building 0, which every pool holds.
#   python experiments/pipeline.py -m +study=generalisation [hydra/launcher=joblib hydra.launcher.n_jobs=3]
#   python experiments/sweep_summary.py sweep=<its multirun folder>
# Cost: each job is a default pipeline; at ddqn.total_frames=300000, 6 jobs (the two pools) took
# 55 min side by side, 3 at a time, on the project's 2-core VM (docs/results/2026-12-25_generalisation).
hydra:
  sweeper:
    params:
      ddqn.seed: 0,1,2
      map.pool: "null,\
        {every:spread,maps:[{seed:0},{seed:1},{seed:2},{seed:4}]},\
        {every:spread,maps:[{seed:0},{seed:1},{seed:2},{seed:4},{seed:5},{seed:6},{seed:7},\
        {seed:8},{seed:9},{seed:10},{seed:11},{seed:12},{seed:13},{seed:14},{seed:15},{seed:16}]}"
