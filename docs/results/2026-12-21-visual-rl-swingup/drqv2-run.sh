#!/usr/bin/env bash
# DrQ-v2 on dmc/cartpole-swingup at the AAC run's CPU frame settings (48x48 fast-aa lookatcart,
# 4 envs, action repeat 4, frame stack 3), DrQ-v2's own networks (drqv2 encoder, trunk 50,
# 1024x1024 heads) and published learning settings, except: batch 128, replay 100k, the
# sigma schedule over 100k env steps, and 2 updates per 16 env steps (one per 2 agent steps
# per env, as the official update_every_steps = 2). Untuned first settings; seed 1000.
# Resumable: rerun this script.
set -euo pipefail
S2V=~/s2v-bin/bin/s2v
OUT=~/s2v-runs/drqv2-swingup/seed1000
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train drqv2 --resume "$OUT"; fi
exec nice -n 10 "$S2V" train drqv2 --task dmc/cartpole-swingup --seed 1000 --out "$OUT" \
  --set env.num_envs=4 --set env.pixels.action_repeat=4 \
  --set env.pixels.width=48 --set env.pixels.height=48 --set 'env.pixels.preset="fast-aa"' \
  --set 'env.pixels.cameras=["lookatcart"]' \
  --set drq.batch_size=128 --set drq.buffer_size=100000 --set drq.training_freq=16 \
  --set drq.utd=0.125 --set drq.std_schedule_env_steps=100000 \
  --set eval.every=10000 --set eval.episodes=10 --set run.log_every=2000 \
  --set run.checkpoint_every=20000 --set run.total_env_steps=300000 \
  --set run.threads=1 --set run.env_threads=1 --set run.progress=false
