#!/usr/bin/env bash
# The part of tools/check_wheel.sh that runs in its private mount namespace (see there).
# usage: check_wheel_inside.sh WORK WHEEL_NAME HIDDEN_DIR... -- TINY_TRAIN_ARGS...
set -euo pipefail
WORK="$1" WHEEL="$2"
shift 2
hidden=()
while [[ "$1" != "--" ]]; do hidden+=("$1"); shift; done
shift
TINY=("$@")
log() { printf '[check-wheel] %s\n' "$*" >&2; }
T0=$SECONDS
step() { log "($((SECONDS - T0)) s in the namespace) $*"; }
fail() { log "FAILED: $*"; exit 1; }

for d in "${hidden[@]}"; do
  mount -t tmpfs tmpfs "$d"
done
# Nothing of a checkout in the environment either.
unset LD_LIBRARY_PATH S2V_DEPS_DIR S2V_ASSETS_DIR LIBTORCH MUJOCO_DYNAMIC_LINK_DIR S2V_BIN \
  PYTHONPATH VIRTUAL_ENV
export OMP_WAIT_POLICY=PASSIVE RUST_BACKTRACE=0

step "new venv in $WORK/venv; pip install $WHEEL (torch and mujoco from PyPI / the copied wheels)"
PY="$WORK/venv/bin/python"
S2V="$WORK/venv/bin/s2v"
# (A venv already there is reused: only when this script is rerun by hand on a kept folder.)
if [[ ! -x "$S2V" ]]; then
  python3 -m venv "$WORK/venv"
  t=$SECONDS
  "$PY" -m pip install --quiet --disable-pip-version-check --only-binary=:all: \
    --find-links "$WORK/wheels" "$WORK/wheels/$WHEEL" >&2
  log "pip install took $((SECONDS - t)) s; venv $(du -sh "$WORK/venv" | cut -f1)"
fi
"$PY" -m pip list --disable-pip-version-check 2>/dev/null | grep -Ei '^(s2v|torch|mujoco|numpy|gymnasium|triton) ' >&2

mkdir -p "$WORK/elsewhere"
cd "$WORK/elsewhere"

step "s2v envs"
"$S2V" envs > envs.txt || fail "s2v envs"
grep -q "dmc/walker-run" envs.txt || fail "s2v envs lists no dmc/walker-run"
log "s2v envs: $(grep -c . envs.txt) lines"

step "s2v train sac (tiny, seeded: the metrics comparison's wheel side)"
"$S2V" train sac "${TINY[@]}" --out "$WORK/wheel-run" > sac.log 2>&1 || { cat sac.log >&2; fail "s2v train sac"; }

step "run.device=cuda: libtorch_cuda and the nvidia-* libraries load from site-packages"
site="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
if ldd "$site/torch/lib/libtorch_cuda.so" | grep "not found"; then
  fail "libtorch_cuda.so of the installed torch misses libraries"
fi
status=0
"$S2V" train sac --task dmc/cartpole-balance --seed 0 --out "$WORK/cuda-run" \
  --set run.device=cuda --set run.total_env_steps=200 > cuda.log 2>&1 || status=$?
if [[ $status -eq 0 ]]; then
  log "run.device=cuda trained on a GPU: $(grep -o '"device":"[^"]*"' "$WORK/cuda-run/meta.json" | head -n 1)"
elif grep -q "libtorch sees no CUDA GPU" cuda.log; then
  log "run.device=cuda: libtorch_cuda loaded from site-packages; no GPU here, so the clear error:"
  tail -n 1 cuda.log | cut -c1-240 >&2
else
  cat cuda.log >&2
  fail "run.device=cuda failed for another reason than the missing GPU"
fi

step "s2v train dagger from it (pixels)"
DAGGER=(--set run.total_env_steps=400 --set run.threads=1 --set run.env_threads=1
  --set run.progress=false --set run.log_every=200 --set run.checkpoint_every=400
  --set env.num_envs=2 --set env.pixels.width=16 --set env.pixels.height=16
  --set env.pixels.frame_stack=2 --set eval.every=200 --set eval.episodes=1
  --set 'student.encoder="tiny"' --set 'student.head.hidden=[16]' --set dagger.n_collect=32
  --set dagger.batch_size=16 --set dagger.learning_starts=32 --set dagger.buffer_size=2000)
"$S2V" train dagger --task dmc/cartpole-balance --teacher "$WORK/wheel-run" --seed 2 \
  --out "$WORK/runs/dagger" "${DAGGER[@]}" > dagger.log 2>&1 || { cat dagger.log >&2; fail "s2v train dagger"; }
cp -r "$WORK/wheel-run" "$WORK/runs/sac"

step "s2v eval --pixels on the student"
"$S2V" eval --checkpoint "$WORK/runs/dagger" --episodes 1 --pixels --out "$WORK/eval" > eval.log 2>&1 || { cat eval.log >&2; fail "s2v eval"; }
grep -m1 '"mean_return"' eval.log >&2 || true

step "s2v report on the two runs"
"$S2V" report "$WORK/runs" --include-unfinished > report.log 2>&1 || { cat report.log >&2; fail "s2v report"; }
ls "$WORK/runs/report" | head -5 >&2

step "python: make_vec('dmc/walker-run', 4, obs_mode='rgb') steps; load_policy; every task's model"
"$PY" - "$WORK/runs/sac" "$WORK/runs/dagger" <<'PY' || fail "the Python API"
import sys, time
import numpy as np
import s2v
print("s2v", s2v.__version__, "MuJoCo", s2v.mujoco_version(), "models in", s2v._native.asset_dir(),
      file=sys.stderr)
assert "site-packages/s2v/_assets" in str(s2v._native.asset_dir()), s2v._native.asset_dir()
e = s2v.make_vec("dmc/walker-run", 4, obs_mode="rgb")
obs, info = e.reset(seed=0)
t = time.perf_counter()
for _ in range(20):
    obs, r, term, trunc, info = e.step(e.action_space.sample())
print(f"make_vec walker-run rgb: obs {obs.dtype} {obs.shape}, 20 steps in "
      f"{time.perf_counter() - t:.2f} s, mean pixel {obs.mean():.1f}", file=sys.stderr)
assert obs.shape[0] == 4 and obs.dtype == np.uint8 and obs.std() > 0
e.close()
import torch
teacher = s2v.load_policy(sys.argv[1])
student = s2v.load_policy(sys.argv[2])
env = s2v.make("dmc/cartpole-balance")
o, _ = env.reset(seed=0)
with torch.no_grad():
    a = teacher(torch.as_tensor(o).unsqueeze(0))
print(f"load_policy: teacher action {a.shape}, student {type(student).__name__}", file=sys.stderr)
bad = []
tasks = [t["id"] for t in s2v.tasks()]
for task in tasks:
    try:
        s2v.make(task).close()
    except Exception as err:  # noqa: BLE001 - report every task that does not load
        bad.append(f"{task}: {err}")
print(f"{len(tasks) - len(bad)} of {len(tasks)} tasks built from the packaged model files",
      file=sys.stderr)
assert not bad, "\n".join(bad)
PY

step "s2v train: Ctrl-C (SIGINT) checkpoints and exits 130 through the console script"
"$S2V" train sac --task dmc/cartpole-balance --seed 0 --out "$WORK/sigint-run" \
  --set run.total_env_steps=500000 --set run.progress=false > sigint.log 2>&1 &
train_pid=$!
for _ in $(seq 1 120); do
  [[ -s "$WORK/sigint-run/metrics.jsonl" ]] && break
  kill -0 "$train_pid" 2>/dev/null || break
  sleep 1
done
kill -INT "$train_pid"
status=0
wait "$train_pid" || status=$?
[[ $status -eq 130 ]] || { cat sigint.log >&2; fail "s2v train ended with status $status on SIGINT, not 130"; }
grep -q "resume with" sigint.log || { cat sigint.log >&2; fail "s2v train did not checkpoint on SIGINT"; }
log "$(tail -n 1 sigint.log)"

step "s2v demo: starts its runs, then SIGTERM stops it with status 143"
"$S2V" demo --out "$WORK/demo-sigterm" --seeds 1 --jobs 1 > demo-sigterm.log 2>&1 &
demo_pid=$!
for _ in $(seq 1 120); do
  [[ -n "$(find "$WORK/demo-sigterm" -name metrics.jsonl -size +0 2>/dev/null | head -n 1)" ]] && break
  kill -0 "$demo_pid" 2>/dev/null || break
  sleep 1
done
[[ -n "$(find "$WORK/demo-sigterm" -name metrics.jsonl -size +0 2>/dev/null | head -n 1)" ]] \
  || { cat demo-sigterm.log >&2; fail "s2v demo wrote no metrics within 120 s"; }
kill -TERM "$demo_pid"
status=0
wait "$demo_pid" || status=$?
tail -n 3 demo-sigterm.log >&2
[[ $status -eq 143 ]] || { cat demo-sigterm.log >&2; fail "s2v demo ended with status $status on SIGTERM, not 143"; }
log "s2v demo stopped on SIGTERM with status 143; runs: $(ls "$WORK/demo-sigterm" | tr '\n' ' ')"

step "s2v demo, the whole of it, as the README runs it (5-7 min on a quiet 2-core VM)"
t=$SECONDS
"$S2V" demo --out "$WORK/demo" > demo.log 2>&1 || { cat demo.log >&2; fail "s2v demo failed"; }
grep -q "^Recommendation: " demo.log || { cat demo.log >&2; fail "s2v demo printed no recommendation"; }
[[ -s "$WORK/demo/report/report.md" && -s "$WORK/demo/report/summary.json" ]] \
  || fail "s2v demo wrote no report/report.md and summary.json"
sed -n '/^dmc\/cartpole-balance (return)/,$p' demo.log >&2
log "the whole demo from the wheel took $((SECONDS - t)) s"

step "auditwheel show (the wheel as built, in the copied folder)"
"$PY" -m pip install --quiet --disable-pip-version-check --only-binary=:all: \
  "auditwheel==6.8.2" "pyelftools==0.33" >&2
"$WORK/venv/bin/auditwheel" show "$WORK/wheels/$WHEEL" >&2 || fail "auditwheel show"
"$WORK/venv/bin/auditwheel" show --json "$WORK/wheels/$WHEEL" > auditwheel.json
"$PY" - auditwheel.json <<'PY' || fail "auditwheel show: not a manylinux wheel"
import json, sys
r = json.load(open(sys.argv[1]))
print(f"[check-wheel] auditwheel show: overall tag {r['overall_tag']}, external libraries "
      f"{sorted(r['external_libs']) or 'none'}", file=sys.stderr)
assert r["overall_tag"].startswith("manylinux_") and not r["external_libs"], r
PY

step "with libEGL hidden: a pixel rollout names the packages to install"
for lib in /usr/lib/x86_64-linux-gnu/libEGL.so.1 /usr/lib/x86_64-linux-gnu/libEGL_mesa.so.0; do
  [[ -e "$lib" ]] && mount --bind /dev/null "$(readlink -f "$lib")"
done
if "$S2V" rollout --task dmc/cartpole-balance --steps 2 --pixels --out "$WORK/egl" > egl.log 2>&1; then
  fail "a pixel rollout succeeded with libEGL hidden"
fi
cat egl.log >&2
grep -q "libegl1 libegl-mesa0 libgl1-mesa-dri" egl.log || fail "the EGL message names no Debian packages"
grep -q "conda install" egl.log || fail "the EGL message names no conda packages"
"$PY" -c "import s2v; s2v.make('dmc/cartpole-balance', obs_mode='rgb').reset(seed=0)" > egl-py.log 2>&1 \
  && fail "a pixel env reset in Python succeeded with libEGL hidden"
tail -n 1 egl-py.log >&2
grep -q "libegl1" egl-py.log || fail "the Python error names no Debian packages"
step "done in the namespace"
