#!/usr/bin/env bash
# The finger-spin state teacher was still rising at 200k env steps (556.1): extend it to 500k, then 1M (argument: the new budget)
# (a resume may raise the budget; the change is recorded in the run's config).
set -euo pipefail
exec nice -n 15 ~/s2v-bin-s15/bin/s2v train sac --resume ~/s2v-runs/finger-spin/sac-seed1000 --set run.total_env_steps=${1:-500000}
