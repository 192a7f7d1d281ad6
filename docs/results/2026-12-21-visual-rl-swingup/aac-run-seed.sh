#!/usr/bin/env bash
# AAC on dmc/cartpole-swingup at the demo's CPU settings (48x48 fast-aa lookatcart, tiny CNN),
# untuned seed 1000, 500k env steps; resumable: rerun this script.
set -euo pipefail
S2V=~/s2v-bin/bin/s2v
SEED=${1:-1000}
OUT=~/s2v-runs/aac-swingup/seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train aac --resume "$OUT"; fi
exec nice -n 10 "$S2V" train aac --task dmc/cartpole-swingup --seed "$SEED" --out "$OUT" \
  --set actor.encoder=tiny --set 'actor.head.hidden=[256,256]' --set 'critic.hidden=[128,128]' \
  --set env.num_envs=4 --set env.pixels.action_repeat=4 --set sac.batch_size=128 \
  --set sac.buffer_size=100000 --set sac.learning_starts=2000 --set sac.utd=0.5 \
  --set eval.every=10000 --set eval.episodes=10 --set run.log_every=2000 \
  --set run.checkpoint_every=10000 --set run.total_env_steps=100000 \
  --set env.pixels.width=48 --set env.pixels.height=48 --set 'env.pixels.preset="fast-aa"' \
  --set 'env.pixels.cameras=["lookatcart"]' --set run.threads=1 --set run.env_threads=1 --set run.progress=false
