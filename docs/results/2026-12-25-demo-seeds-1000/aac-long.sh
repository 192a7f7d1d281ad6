#!/usr/bin/env bash
# The demo's AAC (its resolved config.toml from the session-15 demo run, same seed) allowed to
# converge: no wall-clock cap, 30k env steps, evaluations every 3k (10 episodes), checkpoints
# every 5k. Resumable: rerun with the same seed.
set -euo pipefail
S2V=~/s2v-bin-s15/bin/s2v  # make install PREFIX=~/s2v-bin-s15 (026cb33; AAC unchanged since)
SEED=$1
cd "$(dirname "$0")"  # aac-demo-seed$SEED.toml (the demo run's AAC config.toml) lies beside this script
OUT=~/s2v-runs/demo-s15/aac-long/seed$SEED  # outside the tree
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 5 "$S2V" train aac --resume "$OUT"; fi
exec nice -n 5 "$S2V" train aac --task dmc/cartpole-balance --config "aac-demo-seed$SEED.toml" \
  --seed "$SEED" --out "$OUT" --set run.max_wall_s=0 --set run.total_env_steps=30000 \
  --set eval.every=3000 --set run.checkpoint_every=5000 --set run.progress=false
