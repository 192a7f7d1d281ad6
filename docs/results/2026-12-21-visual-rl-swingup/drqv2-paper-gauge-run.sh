#!/usr/bin/env bash
# s2v's DrQ-v2 at its published DMC preset (84x84, repeat 2, drqv2 encoder, 1024x1024 heads,
# batch 256, 1 env, learning from 4000 frames), tuning seed 1003, the first 500 updates with the
# actor_pre_tanh gauge logged every 200 env steps. Usage: run.sh SEED. Resumable: rerun.
set -euo pipefail
S2V=~/s2v-bin4/bin/s2v
SEED=${1:-1003}
OUT=~/s2v-runs/drqv2-paper-gauge/seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train drqv2 --resume "$OUT"; fi
exec nice -n 10 "$S2V" train drqv2 --task dmc/cartpole-swingup --seed "$SEED" --out "$OUT" \
  --set run.total_env_steps=6000 --set run.log_every=200 --set eval.every=6000 \
  --set run.checkpoint_every=2000 --set run.threads=1 --set run.env_threads=1 --set run.progress=false
