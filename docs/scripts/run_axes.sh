#!/bin/bash
# per-axis check: re-simulate the compare scenario's datasets (20 s, seeds 1..10) and run both estimators
cd /work/main
for m in circular-planar constant-rate-accel; do for g in local global; do
  [ $m = circular-planar ] && [ $g = global ] && continue
  for s in $(seq 1 10); do
    flag=""; [ $g = global ] && flag="--global-pose"
    d=/tmp/res/axes/all/$m-$g-s$s
    target/release/vicalib simulate --motion $m --duration 20 --seed $s $flag --out $d-data >/dev/null
    for e in msckf smoother; do target/release/vicalib run --estimator $e --data $d-data --out $d-$e >/dev/null; done
  done
done; done
