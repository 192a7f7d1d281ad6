#!/usr/bin/env bash
# AAC on dmc/finger-spin, seed ARG2, budget ARG1 (default 200k env steps): the swingup CPU
# preset untuned (as aac.sh of session 15 ran seed 1000, whose 100k run was extended to 200k),
# the task's action repeat 2. Resumable: rerun it.
set -euo pipefail
S2V=${S2V:-$HOME/s2v-bin-s16/bin/s2v}
BUDGET=${1:-200000}
SEED=${2:?usage: finger-aac.sh BUDGET SEED}
OUT=$HOME/s2v-runs/finger-spin/aac-seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train aac --resume "$OUT"; fi
exec nice -n 10 "$S2V" train aac --task dmc/finger-spin --seed "$SEED" --out "$OUT" \
  --set actor.encoder=tiny --set 'actor.head.hidden=[256,256]' --set 'critic.hidden=[128,128]' \
  --set env.num_envs=4 --set env.pixels.action_repeat=2 --set sac.batch_size=128 \
  --set sac.buffer_size=100000 --set sac.learning_starts=2000 --set sac.utd=0.5 \
  --set eval.every=10000 --set eval.episodes=10 --set eval.final_points=3 --set run.log_every=2000 \
  --set run.checkpoint_every=10000 --set run.total_env_steps="$BUDGET" \
  --set env.pixels.width=48 --set env.pixels.height=48 --set 'env.pixels.preset="fast-aa"' \
  --set run.threads=1 --set run.env_threads=1 --set run.progress=false
