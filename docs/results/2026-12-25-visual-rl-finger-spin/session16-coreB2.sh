#!/usr/bin/env bash
# Session 16, core B after the finger-spin AAC extension: DrQ-v2 seed 1000, AAC seed 1001,
# DrQ-v2 seed 1001 on dmc/finger-spin, 200k env steps each, from ~/s2v-bin-s16. Resumable.
set -euo pipefail
H=~/s2v-runs/scripts-s16
$H/finger-drqv2.sh 200000 1000 >> ~/s2v-runs/finger-spin/drqv2-1000.log 2>&1
$H/finger-aac.sh 200000 1001 >> ~/s2v-runs/finger-spin/aac-1001.log 2>&1
$H/finger-drqv2.sh 200000 1001 >> ~/s2v-runs/finger-spin/drqv2-1001.log 2>&1
