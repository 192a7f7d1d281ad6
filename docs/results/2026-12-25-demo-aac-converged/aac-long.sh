#!/usr/bin/env bash
# The demo's AAC (its resolved config.toml from this demo run, same seed) allowed to converge:
# no wall-clock cap, 40k env steps, evaluations every 3k (10 episodes), checkpoints every 5k.
# Resumable: rerun with the same seed.
set -euo pipefail
S2V=~/s2v-bin/bin/s2v
SEED=$1
cd "$(dirname "$0")"  # aac-demo-seed$SEED.toml (the demo run's AAC config.toml) lies beside this script
OUT=~/s2v-runs/demo-s14/aac-long/seed$SEED  # outside the tree
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train aac --resume "$OUT"; fi
exec nice -n 10 "$S2V" train aac --task dmc/cartpole-balance --config "aac-demo-seed$SEED.toml" \
  --seed "$SEED" --out "$OUT" --set run.max_wall_s=0 --set run.total_env_steps=40000 \
  --set eval.every=3000 --set run.checkpoint_every=5000 --set run.progress=false
