#!/usr/bin/env bash
# DrQ-v2 on dmc/cartpole-swingup with AAC's CPU frames and networks (48x48 fast-aa
# lookatcart, 4 envs, action repeat 4, tiny encoder + trunk 50, 256x256 heads) and the official
# code's schedule: one update per 4 env steps (update_every_steps = 2 agent steps at repeat 2),
# sigma 1.0 -> 0.1 over 200k env steps (easy.yaml's 100k agent steps x repeat 2), 4000 seed
# frames, batch 256: the settings tuned on seeds 1003 and 1000 (drqv2-sched-run.sh), run on
# seeds never tuned on (1001, 1002, 1004), with 3 final evaluation points. Resumable: rerun it.
set -euo pipefail
S2V=~/s2v-bin-s15/bin/s2v  # make install PREFIX=~/s2v-bin-s15, at 026cb33 for the session-15 runs
SEED=${1:?usage: drqv2-report-run.sh SEED}
OUT=~/s2v-runs/drqv2-report/seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train drqv2 --resume "$OUT"; fi
exec nice -n 10 "$S2V" train drqv2 --task dmc/cartpole-swingup --seed "$SEED" --out "$OUT" \
  --set actor.encoder=tiny --set 'actor.head.hidden=[256,256]' --set 'critic.hidden=[256,256]' \
  --set env.num_envs=4 --set env.pixels.action_repeat=4 \
  --set env.pixels.width=48 --set env.pixels.height=48 --set 'env.pixels.preset="fast-aa"' \
  --set 'env.pixels.cameras=["lookatcart"]' --set drq.augment_pad=2 \
  --set drq.batch_size=256 --set drq.buffer_size=100000 --set drq.training_freq=16 \
  --set drq.utd=0.25 --set drq.std_schedule_env_steps=200000 --set drq.learning_starts=4000 \
  --set eval.every=10000 --set eval.episodes=10 --set eval.final_points=3 --set run.log_every=1000 \
  --set run.checkpoint_every=10000 --set run.total_env_steps=150000 \
  --set run.threads=1 --set run.env_threads=1 --set run.progress=false
