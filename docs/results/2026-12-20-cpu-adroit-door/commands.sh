#!/bin/bash
# The exact commands behind this comparison (2026-12-20, the 2-core Debian VM, no GPU).
# Run from a checkout after `make build`; RUNS is where the run directories go (outside the tree).
# The compare ran first with JOBS=1 (14:09-14:33 UTC, beside a DAgger run) and was then stopped
# (SIGTERM: the running teachers checkpointed) and resumed with JOBS=2; a rerun resumes, it does not restart.
set -euo pipefail
RUNS=${RUNS:-$HOME/s2v-runs/s8/results}
S2V=${S2V:-./target/release/s2v}
JOBS=${JOBS:-2}
V=(env.num_envs=4 env.pixels.width=64 env.pixels.height=64 eval.every=5000 eval.episodes=10 run.log_every=1000 run.checkpoint_every=0)
P=(ppo.anneal_lr=true eval.every=200000 eval.episodes=10 run.checkpoint_every=262144)
D=(student.encoder=tiny dagger.n_collect=500 dagger.batch_size=64 dagger.buffer_size=60000 dagger.learning_starts=1000 dagger.bc_threshold=0.01)
A=(actor.encoder=tiny 'critic.hidden=[256,256]' sac.batch_size=128 sac.buffer_size=60000 sac.learning_starts=2000 run.max_wall_s=1200)
NOTE="**CPU scale, not the paper's.** adroit/door-v2 (the sign-fixed dense reward; success, observation and dynamics are door-v1's), 3 seeds, 2 runs at once on 2 CPU cores (one core each). Stage 1: state PPO (the Adroit preset, learning rate annealed), 1.6M env steps. Stage 2: DAgger, 30000 env steps, BC threshold 0.01, batch 64, 500 env steps per round. AAC: the paper's Adroit column (gamma 0.95, UTD 0.125, autotuned entropy) with batch 128, stopped at 1200 s of wall-clock. Both visual policies: 64x64 RGB from the fixed camera (the paper: 128x128) through the 2-layer tiny CNN and a 256x256 head, 200-step episodes, 10 evaluation episodes."
args=()
for s in "${P[@]}"; do args+=(--set-ppo "$s"); done
for s in "${V[@]}" "${D[@]}"; do args+=(--set-dagger "$s"); done
for s in "${V[@]}" "${A[@]}"; do args+=(--set-aac "$s"); done
$S2V compare --task adroit/door-v2 --teacher ppo --seeds 3 --jobs "$JOBS" \
  --budget-ppo 1600000 --budget-dagger 30000 --budget-aac 1000000 --out "$RUNS/adroit-door" "${args[@]}" \
  --scale-note "$NOTE"

# The report (its note adds the load).
$S2V report "$RUNS" --out docs/results/2026-12-20-cpu-adroit-door/report \
  --title "S2V DAgger vs AAC at CPU scale: Adroit door (PPO teachers)" \
  --scale-note "$NOTE Part of stage 1 (seeds 0-2) ran beside a nice -n 19 build that took about 10% of the CPU, so the teachers' wall-clock is slightly inflated (against S2V)."
