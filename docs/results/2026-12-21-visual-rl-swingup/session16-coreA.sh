#!/usr/bin/env bash
# Session 16, core A: finish DrQ-v2 swingup seeds 1001 and 1002 (150k), then start 1004. Resumable.
set -euo pipefail
for s in 1001 1002 1004; do
  ~/s2v-runs/scripts-s15/drqv2-report-run.sh $s >> ~/s2v-runs/drqv2-report-$s.log 2>&1
done
