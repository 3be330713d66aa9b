#!/bin/sh
# The pilot trainings of PLAN.md §1.1 (one per space, seeds 3001-3003, never study seeds):
# the study's training settings on ref9:0.08. Resumable: rerun to continue.
set -e
cd "$(dirname "$0")/../../../.."
ITER=${ITER:-100}
for pair in imu:3001 imu-force:3002 imu-contacts:3003; do
  obs=${pair%%:*}; seed=${pair##*:}
  out=docs/study/pilot/train/$obs-$seed
  resume=""; [ -f "$out/checkpoint.bin" ] && resume="--resume"
  target/release/trainer train --obs "$obs" --seed "$seed" --iterations "$ITER" \
    --episode-steps 5000 --terrain ref9:0.08 --actions ref9 --friction-range 0.8,1.5 \
    --workers 2 --out "$out" $resume
done
