#!/usr/bin/env bash
# Session 16, core A after coreA.sh (DrQ-v2 swingup seeds to 150k): extend seed 1002 (57% and
# still rising at 150k) to 300k env steps. Resumable.
set -euo pipefail
while pgrep -f "coreA\.sh" > /dev/null; do sleep 60; done
~/s2v-runs/scripts-s16/drqv2-extend.sh 1002 >> ~/s2v-runs/drqv2-report-1002.log 2>&1
