#!/bin/sh
# The pilot training of PLAN.md §1.1: imu, seed 3001 (never a study seed), the study's
# training settings of its day on ref9:0.08. It first looped over imu-force:3002 and
# imu-contacts:3003 too; they were stopped before they began (PLAN.md §1.1). Resumable.
set -e
cd "$(dirname "$0")/../../../.."
ITER=${ITER:-100}
for pair in imu:3001; do
  obs=${pair%%:*}; seed=${pair##*:}
  out=docs/study/pilot/train/$obs-$seed
  resume=""; [ -f "$out/checkpoint.bin" ] && resume="--resume"
  target/release/trainer train --obs "$obs" --seed "$seed" --iterations "$ITER" \
    --episode-steps 5000 --terrain ref9:0.08 --actions ref9 --friction-range 0.8,1.5 \
    --workers 2 --out "$out" $resume
done
