#!/usr/bin/env bash
# AAC on dmc/finger-spin at the cartpole-swingup AAC runs' CPU settings (48x48 fast-aa frames of
# the task's default camera, tiny CNN + 256x256 head, 128x128 state critics, 4 envs, batch 128,
# replay 100k, 2000 warm-up env steps, utd 0.5), the task's own action repeat 2, 100k env steps.
# Untuned: these are the swingup settings as they were. Resumable: rerun this script.
set -euo pipefail
S2V=~/s2v-bin-s15/bin/s2v  # make install PREFIX=~/s2v-bin-s15, at 026cb33
SEED=${1:-1000}
OUT=~/s2v-runs/finger-spin/aac-seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train aac --resume "$OUT"; fi
exec nice -n 10 "$S2V" train aac --task dmc/finger-spin --seed "$SEED" --out "$OUT" \
  --set actor.encoder=tiny --set 'actor.head.hidden=[256,256]' --set 'critic.hidden=[128,128]' \
  --set env.num_envs=4 --set env.pixels.action_repeat=2 --set sac.batch_size=128 \
  --set sac.buffer_size=100000 --set sac.learning_starts=2000 --set sac.utd=0.5 \
  --set eval.every=10000 --set eval.episodes=10 --set run.log_every=2000 \
  --set run.checkpoint_every=10000 --set run.total_env_steps=100000 \
  --set env.pixels.width=48 --set env.pixels.height=48 --set 'env.pixels.preset="fast-aa"' \
  --set run.threads=1 --set run.env_threads=1 --set run.progress=false
