#!/bin/bash
# usage: tools/det_runs.sh BIN OUTDIR [TEACHER_DIR]
# Short runs of every method on dmc/cartpole-balance with one thread each, for a before/after
# comparison of a refactor (tools/det_compare.py BEFORE AFTER). DAgger learns from TEACHER_DIR
# (default /tmp/det/teacher), a copy of the first SAC run made here, so both sides use one teacher.
set -e
export RUST_BACKTRACE=0
BIN=$1; OUT=$2; TEACHER=${3:-/tmp/det/teacher}; T=dmc/cartpole-balance
rm -rf "$OUT"; mkdir -p "$OUT"
C="--set run.threads=1 --set run.env_threads=1 --set run.progress=false --set run.log_every=500 --set eval.episodes=2"
$BIN train sac --task $T --out $OUT/sac $C --set run.total_env_steps=4000 --set eval.every=2000 --set sac.learning_starts=1000 --set sac.batch_size=64 --set run.checkpoint_every=2000
$BIN train ppo --task $T --out $OUT/ppo $C --set run.total_env_steps=4096 --set eval.every=2048 --set ppo.num_envs=4 --set ppo.rollout_steps=64 --set ppo.update_epochs=2 --set ppo.num_minibatches=4
# the teacher is one fixed checkpoint (the before-run's SAC), so DAgger's input is the same both times
[ -e "$TEACHER" ] || cp -a "$OUT/sac" "$TEACHER"
$BIN train dagger --task $T --teacher $TEACHER --out $OUT/dagger $C --set run.total_env_steps=3000 --set eval.every=1500 --set env.num_envs=2 --set dagger.learning_starts=500 --set dagger.n_collect=500 --set dagger.batch_size=32 --set dagger.buffer_size=10000
$BIN train aac --task $T --out $OUT/aac $C --set run.total_env_steps=2000 --set eval.every=1500 --set env.num_envs=2 --set sac.learning_starts=1000 --set sac.batch_size=32 --set sac.buffer_size=10000
$BIN train drqv2 --task $T --out $OUT/drqv2 $C --set run.total_env_steps=2000 --set eval.every=1000 --set drq.learning_starts=500 --set drq.batch_size=32 --set drq.std_schedule_env_steps=1000 --set drq.buffer_size=10000
