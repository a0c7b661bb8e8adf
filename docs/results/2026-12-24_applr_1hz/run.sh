#!/bin/bash
# APPLR-style TD3 at 1 Hz (APPLR's own time_step: 1 s), the 1 Hz learner's horizon, 3 seeds
cd /work/wt_applr
export PYTHONPATH=/work/wt_applr
exec /work/main/.venv/bin/python experiments/pipeline.py -m ddqn.seed=0,1,2 'applr.seed=${ddqn.seed}' \
  applr.enabled=true applr.num_threads=1 applr.gamma=0.98 applr.n_step=5 applr.learning_starts=500 \
  applr.checkpoint_every=5000 applr.curve.every=10000 \
  ddqn.num_threads=1 ddqn.gamma=0.98 reward.gamma=0.998 ddqn.n_step=5 tuner.decision_period=10 \
  ddqn.total_frames=80000 ddqn.updates_per_frame=1.25 ddqn.exploration.decay=10000 \
  ddqn.learning_starts=500 ddqn.checkpoint_every=5000 ddqn.curve.every=10000 progress=false \
  stages_dir=/tmp/runs/g998/stages hydra/launcher=joblib hydra.launcher.n_jobs=3 \
  hydra.sweep.dir=/tmp/runs/applr1hz/multirun
