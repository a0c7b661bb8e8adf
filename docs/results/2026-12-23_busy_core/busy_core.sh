#!/bin/bash
# Issue 21 item 3: collect, MDN-RNN and appld alone and beside a one-core busy loop,
# fixed 2 threads (follow_load=false) and governed (true). Wall time of the whole process.
# S: a stages_dir holding the collect and vae folders named below (those of
# docs/results/2026-12-23_g998_800k/); OUT: where the run folders and results.txt go.
# A second round must use a fresh OUT: collect and mdnrnn reuse what a run folder holds.
cd "$(dirname "$0")/../../.."
S=${S:?set S to the stages_dir}
OUT=${OUT:-/tmp/busy}
mkdir -p "$OUT"
PY=${PY:-.venv/bin/python}
cmd_collect="experiments/collect.py collect.total_frames=${CF:-4800} collect.frames_per_batch=800"
cmd_mdnrnn="experiments/mdnrnn.py inputs.collect=$S/collect-fc071653bf48 inputs.vae=$S/vae-b4c2ade4e691 mdnrnn.train.max_steps=${MS:-500} mdnrnn.train.eval_every=250"
cmd_appld="experiments/appld.py appld.total_frames=${AF:-3200} appld.train.epochs=10"
for stage in collect mdnrnn appld; do
  for busy in 0 1; do
    for F in false true; do
      [ $busy = 1 ] && { python3 -c "while True: pass" & BUSY=$!; sleep 1; }
      c="cmd_$stage"
      t0=$(date +%s.%N)
      $PY ${!c} $stage.follow_load=$F progress=false hydra.run.dir=$OUT/out/$stage-$busy-$F > $OUT/$stage-$busy-$F.log 2>&1
      rc=$?
      t1=$(date +%s.%N)
      [ $busy = 1 ] && kill $BUSY
      echo "$stage busy=$busy follow_load=$F rc=$rc wall_s=$(echo "$t1 - $t0" | bc)" | tee -a $OUT/results.txt
    done
  done
done
