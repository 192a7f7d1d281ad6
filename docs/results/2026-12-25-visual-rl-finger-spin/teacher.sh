#!/usr/bin/env bash
# State SAC teacher on dmc/finger-spin with its preset (action repeat 2), 200k env steps,
# the reference return for AAC's "at least 80% of the teacher". Resumable.
set -euo pipefail
S2V=~/s2v-bin-s15/bin/s2v  # make install PREFIX=~/s2v-bin-s15, at 026cb33
SEED=${1:-1000}
OUT=~/s2v-runs/finger-spin/sac-seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train sac --resume "$OUT"; fi
exec nice -n 10 "$S2V" train sac --task dmc/finger-spin --seed "$SEED" --out "$OUT" \
  --set run.total_env_steps=200000 --set eval.every=10000 --set eval.episodes=10 \
  --set run.threads=1 --set run.progress=false
