#!/bin/bash
# The exact commands behind this comparison (2026-12-16, the 2-core Debian VM, no GPU).
# Run from a checkout after `make build`; RUNS is where the run directories go (outside the tree).
set -euo pipefail
RUNS=${RUNS:-$HOME/s2v-runs/s7/results}
S2V=${S2V:-./target/release/s2v}

# 1. DMC: dmc/cartpole-balance with the demo's preset (SAC teacher 20k env steps, DAgger 24k on
#    48x48 lookatcart frames, AAC the same env steps or 280 s), 3 seeds, one run at a time.
$S2V demo --seeds 3 --jobs 1 --out "$RUNS/dmc-cartpole-balance"

# 2. ManiSkill: maniskill/pick-cube-v1, scripted teacher (stage 1 costs 0), DAgger 30k env steps
#    on 2x64x64 RGBD + the rgbd state, AAC stopped at 1250 s; 3 seeds, two runs at once.
V=(env.num_envs=4 'env.pixels.control_mode="pd_ee_delta_pose"' eval.every=4000 eval.episodes=10 run.log_every=1000 run.checkpoint_every=0)
D=(student.encoder=tiny 'student.head.hidden=[256,256]' dagger.n_collect=500 dagger.batch_size=64 dagger.buffer_size=60000 dagger.learning_starts=1000 dagger.bc_threshold=0.002)
A=(actor.encoder=tiny 'actor.head.hidden=[256,256]' 'critic.hidden=[256,256]' sac.batch_size=128 sac.buffer_size=60000 sac.learning_starts=2000 run.max_wall_s=1250)
args=()
for s in "${V[@]}" "${D[@]}"; do args+=(--set-dagger "$s"); done
for s in "${V[@]}" "${A[@]}"; do args+=(--set-aac "$s"); done
$S2V compare --task maniskill/pick-cube-v1 --teacher scripted --seeds 3 --jobs 2 \
  --budget-dagger 30000 --budget-aac 1000000 --out "$RUNS/maniskill-pick-cube" "${args[@]}" \
  --scale-note "**CPU scale, not the paper's.** maniskill/pick-cube-v1, 3 seeds, 2 runs at once on 2 CPU cores (one core each). Stage 1: the task's scripted solution (a function of the state, 0 env steps, 0 s). Stage 2: DAgger, 30000 env steps, BC threshold 0.002, batch 64, 500 env steps per round. AAC: the paper's ManiSkill column (gamma 0.8, UTD 0.25, autotuned entropy) with batch 128, stopped at 1250 s of wall-clock (about S2V's stage 2). Both visual policies: the paper's 2x64x64 RGBD input (base and hand cameras) plus ManiSkill's rgbd-mode state (agent, TCP pose, goal) through the 2-layer tiny CNN and a 256x256 head, pd_ee_delta_pose control, 200-step episodes, 10 evaluation episodes."

# 3. The report over both (Adroit: no run; see README.md).
$S2V report "$RUNS" --out docs/results/2026-12-16-cpu-three-benchmarks/report \
  --title "S2V DAgger vs AAC at CPU scale: DMC and ManiSkill (Adroit: no CPU teacher)"
