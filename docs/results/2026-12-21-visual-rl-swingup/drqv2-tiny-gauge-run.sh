#!/usr/bin/env bash
# DrQ-v2 on dmc/cartpole-swingup with AAC's CPU networks and update ratio, to separate the
# algorithm from the cost of its 84x84 encoder: 48x48 fast-aa lookatcart, 4 envs, action
# repeat 4, frame stack 3, tiny encoder + trunk 50, heads [256,256], 2 updates per agent step
# (AAC's sac.utd = 0.5 per env step), batch 128, replay 100k, shift pad 2 (DrQ-v2's 4 px at
# 84 px, scaled to 48), sigma over 100k env steps, lr 1e-4 (published). Tuning seed 1000.
# Usage: run.sh SEED. Resumable: rerun.
set -euo pipefail
S2V=~/s2v-bin3/bin/s2v
SEED=${1:-1000}
OUT=~/s2v-runs/drqv2-tiny-gauge/seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train drqv2 --resume "$OUT"; fi
exec nice -n 10 "$S2V" train drqv2 --task dmc/cartpole-swingup --seed "$SEED" --out "$OUT" \
  --set actor.encoder=tiny --set 'actor.head.hidden=[256,256]' --set 'critic.hidden=[256,256]' \
  --set env.num_envs=4 --set env.pixels.action_repeat=4 \
  --set env.pixels.width=48 --set env.pixels.height=48 --set 'env.pixels.preset="fast-aa"' \
  --set 'env.pixels.cameras=["lookatcart"]' --set drq.augment_pad=2 \
  --set drq.batch_size=128 --set drq.buffer_size=100000 --set drq.training_freq=16 \
  --set drq.utd=0.5 --set drq.std_schedule_env_steps=100000 --set drq.learning_starts=2000 \
  --set eval.every=10000 --set eval.episodes=10 --set run.log_every=1000 \
  --set run.checkpoint_every=10000 --set run.total_env_steps=20000 \
  --set run.threads=1 --set run.env_threads=1 --set run.progress=false
