#!/usr/bin/env bash
# The paper-tasks campaign at CPU scale (issue 30): one `s2v compare` per task, on seeds
# 1000-1002 (no setting was tuned on them), S2V against AAC (and DrQ-v2 on DMC) under the fair
# protocol (`--aac-budget matched`, compare's default: each visual-RL run starts after its
# seed's S2V student and gets at least that seed's measured S2V wall-clock and env steps).
# Resumable: a rerun skips finished runs and resumes killed ones from their checkpoints.
#
# Usage: campaign.sh TASK [JOBS]   (TASK: one of the names in the case below; JOBS: runs at once)
# Run it from an installed binary (make install PREFIX=~/s2v-bin-s16), so that code changes in
# the tree do not change running jobs; the run directories go outside the tree.
set -euo pipefail
S2V=${S2V:-$HOME/s2v-bin-s16/bin/s2v}
RUNS=${RUNS:-$HOME/s2v-runs/paper-tasks-cpu}
TASK=${1:?usage: campaign.sh TASK [JOBS]}
JOBS=${2:-1}
SEEDS=1000..1003
args=(--seeds "$SEEDS" --jobs "$JOBS" --threads 1)
add() { # add FLAG VALUE...: one `FLAG VALUE` pair per value
  local flag=$1; shift
  for v in "$@"; do args+=("$flag" "$v"); done
}

# The visual side of ManiSkill: the paper's 2x64x64 RGBD input (base and hand cameras) plus the
# rgbd-mode state, driven through pd_ee_delta_pose (the scripted teachers' control mode), 20
# evaluation episodes every 5k env steps. DAgger: the pick-cube student that reached 96% of its
# scripted teacher (docs/benchmarks.md, session 8). AAC: the swingup CPU settings (tiny CNN,
# 256x256 head, batch 128, UTD of the paper's ManiSkill column) with a 100k replay.
maniskill() {
  local V=(env.num_envs=4 'env.pixels.control_mode="pd_ee_delta_pose"' eval.every=5000
    run.log_every=1000 run.checkpoint_every=10000)
  add --set-dagger "${V[@]}" student.encoder=tiny 'student.head.hidden=[256,256]' \
    dagger.n_collect=500 dagger.batch_size=64 dagger.buffer_size=100000 \
    dagger.learning_starts=1000 dagger.bc_threshold=0.002
  add --set-aac "${V[@]}" actor.encoder=tiny 'actor.head.hidden=[256,256]' \
    'critic.hidden=[256,256]' sac.batch_size=128 sac.buffer_size=100000 sac.learning_starts=2000
  args+=(--teacher scripted --budget-dagger 90000 --budget-aac 1000000)
}

# Adroit: state PPO teachers on the sign-fixed v2 reward (evaluated on the paper's success),
# the door-v2 settings that learnt in 15 minutes (docs/results/2026-12-20-cpu-adroit-door),
# with a larger budget; 64x64 RGB of the fixed camera for both visual policies.
adroit() {
  add --set-ppo ppo.anneal_lr=true eval.every=500000 run.checkpoint_every=262144
  local V=(env.num_envs=4 env.pixels.width=64 env.pixels.height=64 eval.every=5000
    run.log_every=1000 run.checkpoint_every=10000)
  add --set-dagger "${V[@]}" student.encoder=tiny 'student.head.hidden=[256,256]' \
    dagger.n_collect=500 dagger.batch_size=64 dagger.buffer_size=100000 \
    dagger.learning_starts=1000 dagger.bc_threshold=0.01
  add --set-aac "${V[@]}" actor.encoder=tiny 'actor.head.hidden=[256,256]' \
    'critic.hidden=[256,256]' sac.batch_size=128 sac.buffer_size=100000 sac.learning_starts=2000
  args+=(--teacher ppo --budget-ppo 5000000 --budget-dagger 90000 --budget-aac 1000000)
}

# DMC: the CPU presets (s2v_exp::cpu_presets: 48x48 fast-aa frames of the task's default
# camera, the tiny CNN; AAC and DrQ-v2 as tuned on cartpole-swingup), with a state SAC teacher
# of 1M env steps (finger-spin's was still creeping up at 500k) and both visual-RL methods.
dmc() {
  args+=(--preset cpu --teacher sac --methods aac,drqv2 --budget-sac 1000000)
}

case "$TASK" in
  stack-cube) id=maniskill/stack-cube-v1; maniskill ;;
  peg-insertion-side) id=maniskill/peg-insertion-side-v1; maniskill ;;
  hammer) id=adroit/hammer-v2; adroit ;;
  pen) id=adroit/pen-v2; adroit ;;
  walker-run) id=dmc/walker-run; dmc ;;
  acrobot-swingup) id=dmc/acrobot-swingup; dmc ;;
  *) echo "unknown task '$TASK': stack-cube, peg-insertion-side, hammer, pen, walker-run or acrobot-swingup" >&2; exit 2 ;;
esac
NOTE="**CPU scale, not the paper's.** $id, seeds 1000-1002 (never tuned on), one core per run, $JOBS run(s) at once on a 2-core VM. Settings: docs/results/2026-12-25-paper-tasks-cpu/campaign.sh ($TASK). The visual-RL runs get at least their seed's measured S2V wall-clock and env steps (--aac-budget matched)."
exec "$S2V" compare --task "$id" --out "$RUNS/$TASK" "${args[@]}" --scale-note "$NOTE" "${@:3}"
