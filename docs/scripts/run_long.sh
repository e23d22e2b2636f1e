#!/bin/bash
# constant-rate-accel with global pose, 120 s instead of 20 s, seeds 1..3, both estimators
cd /work/main
for s in 1 2 3; do
  d=/tmp/res/axes/long/cra-global-120-s$s
  target/release/vicalib simulate --motion constant-rate-accel --duration 120 --seed $s --global-pose --out $d-data >/dev/null
  for e in msckf smoother; do target/release/vicalib run --estimator $e --data $d-data --out $d-$e; done
done
