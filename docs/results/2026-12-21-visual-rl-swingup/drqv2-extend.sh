#!/usr/bin/env bash
# A DrQ-v2 swingup report seed still rising at its 150k budget is extended to 300k env steps
# (the rule, fixed before seed 1004's result: every reported seed still rising at 150k gets
# 300k), with the binary it started on (~/s2v-bin-s15, grid_sample). Usage: drqv2-extend.sh SEED
set -euo pipefail
SEED=${1:?usage: drqv2-extend.sh SEED}
exec nice -n 10 ~/s2v-bin-s15/bin/s2v train drqv2 --resume ~/s2v-runs/drqv2-report/seed$SEED --set run.total_env_steps=300000
