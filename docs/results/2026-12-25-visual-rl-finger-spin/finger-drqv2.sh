#!/usr/bin/env bash
# DrQ-v2 on dmc/finger-spin, seed ARG2, budget ARG1 (default 200k env steps): its CPU preset
# (s2v_exp::cpu_presets, as tuned on cartpole-swingup: 48x48 fast-aa frames of the task's
# default camera, tiny encoder + trunk 50, 256x256 heads, batch 256, one update per 4 env
# steps, sigma 1.0 -> 0.1 over 200k env steps, 4000 seed frames), the task's action repeat 2,
# from a binary with the gather crop (session 16). Resumable: rerun it.
set -euo pipefail
S2V=${S2V:-$HOME/s2v-bin-s16/bin/s2v}
BUDGET=${1:-200000}
SEED=${2:?usage: finger-drqv2.sh BUDGET SEED}
OUT=$HOME/s2v-runs/finger-spin/drqv2-seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train drqv2 --resume "$OUT"; fi
exec nice -n 10 "$S2V" train drqv2 --task dmc/finger-spin --seed "$SEED" --out "$OUT" \
  --set actor.encoder=tiny --set 'actor.head.hidden=[256,256]' --set 'critic.hidden=[256,256]' \
  --set env.num_envs=4 --set env.pixels.width=48 --set env.pixels.height=48 \
  --set 'env.pixels.preset="fast-aa"' --set drq.augment_pad=2 \
  --set drq.batch_size=256 --set drq.buffer_size=100000 --set drq.training_freq=16 \
  --set drq.utd=0.25 --set drq.std_schedule_env_steps=200000 --set drq.learning_starts=4000 \
  --set eval.every=10000 --set eval.episodes=10 --set eval.final_points=3 --set run.log_every=1000 \
  --set run.checkpoint_every=10000 --set run.total_env_steps="$BUDGET" \
  --set run.threads=1 --set run.env_threads=1 --set run.progress=false
