#!/usr/bin/env bash
# Finger-spin AAC seed 1000 ended its 100k budget at 534.2 (68% of the teacher) and still rising:
# extend it (argument: the new budget, default 200k env steps). A resume may raise the budget;
# the change is recorded in the run's config. Resumable: rerun it.
set -euo pipefail
SEED=${2:-1000}
exec nice -n 10 ~/s2v-bin-s15/bin/s2v train aac --resume ~/s2v-runs/finger-spin/aac-seed$SEED --set run.total_env_steps=${1:-200000}
