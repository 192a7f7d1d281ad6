#!/usr/bin/env bash
# Step 0 of the ManiSkill part of the campaign (issues 29, 30): AAC's own small sweep on
# maniskill/pick-cube-v1, on tuning seed 0 (the seed DAgger's ManiSkill settings were tuned on;
# the campaign reports seeds 1000-1002), each setting given the wall-clock DAgger's best
# pick-cube student took (2,704 s to 95%; here a 3,600 s cap) and the campaign's visual input
# (2x64x64 RGBD + rgbd state, pd_ee_delta_pose, 20 evaluation episodes every 5k env steps).
# The best setting becomes the campaign's AAC row for ManiSkill (campaign.sh, maniskill()).
#
# Usage: aac-sweep-pick-cube.sh SETTING [SEED]   (SETTING: base, utd05, batch256, lr1e3, paper-encoder)
# Resumable: rerun it.
set -euo pipefail
S2V=${S2V:-$HOME/s2v-bin-s16/bin/s2v}
SETTING=${1:?usage: aac-sweep-pick-cube.sh SETTING [SEED]}
SEED=${2:-0}
OUT=$HOME/s2v-runs/aac-sweep-pick-cube/$SETTING-seed$SEED
if [[ -d "$OUT/checkpoints" ]]; then exec nice -n 10 "$S2V" train aac --resume "$OUT"; fi
base=(env.num_envs=4 'env.pixels.control_mode="pd_ee_delta_pose"' eval.every=5000
  run.log_every=1000 run.checkpoint_every=10000 run.total_env_steps=1000000 run.max_wall_s=3600
  run.threads=1 run.env_threads=1 run.progress=false
  actor.encoder=tiny 'actor.head.hidden=[256,256]' 'critic.hidden=[256,256]'
  sac.batch_size=128 sac.buffer_size=100000 sac.learning_starts=2000)
case "$SETTING" in
  base) extra=() ;;
  utd05) extra=(sac.utd=0.5) ;;
  batch256) extra=(sac.batch_size=256) ;;
  lr1e3) extra=(sac.lr_actor=0.001 sac.lr_critic=0.001) ;;
  paper-encoder) extra=(actor.encoder=aac_maniskill) ;;
  *) echo "unknown setting '$SETTING'" >&2; exit 2 ;;
esac
sets=()
for s in "${base[@]}" "${extra[@]}"; do sets+=(--set "$s"); done
exec nice -n 10 "$S2V" train aac --task maniskill/pick-cube-v1 --seed "$SEED" --out "$OUT" "${sets[@]}"
