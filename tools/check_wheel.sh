#!/usr/bin/env bash
# `make check-wheel` (issue 31): the relocatable `s2v` wheel, installed as a user would, on a
# machine path with no checkout. Builds the wheel (tools/build_wheel.sh) and the checkout's
# release binary; then, as root in a private mount namespace where this checkout's `.deps`
# and `target` are empty tmpfs mounts, creates a new venv in a new folder, pip-installs the
# wheel with its dependencies (PyPI; the pinned torch/mujoco wheels in .deps/wheels are
# offered through --find-links, copied out first) and, from a folder outside the checkout:
#   s2v envs; s2v train sac -> s2v train dagger -> s2v eval --pixels; s2v report;
#   python: make_vec('dmc/walker-run', 4, obs_mode='rgb') steps, load_policy on that run,
#   every task's model loads from the packaged files;
#   run.device=cuda loads libtorch_cuda and the nvidia-* libraries from site-packages (and,
#   with no GPU here, stops with the clear error);
#   s2v train stops on SIGINT with a checkpoint and status 130;
#   s2v demo starts its runs and stops on SIGTERM with status 143; then the whole demo runs
#   to its recommendation and report (5-7 min on a quiet 2-core VM);
#   auditwheel show;
#   with libEGL hidden (/dev/null bound over it), a pixel rollout fails naming the packages.
# Last, the same seeded tiny SAC run from the wheel's CLI and from target/release/s2v must
# give the same metrics.jsonl, timings aside. Prints the wheel's size and each step's time.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
CARGO="${CARGO:-cargo}"
log() { printf '[check-wheel] %s\n' "$*" >&2; }
T0=$SECONDS
step() { log "($((SECONDS - T0)) s) $*"; }

[[ $(id -u) -eq 0 ]] || { log "needs root (a private mount namespace hides the checkout)"; exit 1; }
command -v unshare >/dev/null || { log "needs unshare (util-linux)"; exit 1; }

step "building the wheel"
wheel="$("$ROOT/tools/build_wheel.sh" "$TARGET_DIR/wheels")"
step "building target/release/s2v (the checkout build the wheel is compared with)"
(cd "$ROOT" && "$CARGO" build --release --quiet -p s2v-cli)
checkout_bin="$TARGET_DIR/release/s2v"

WORK="$(mktemp -d /tmp/s2v-check-wheel.XXXXXX)"
log "work folder $WORK (kept on failure)"
mkdir -p "$WORK/wheels"
cp "$wheel" "$WORK/wheels/"
# The pinned torch and mujoco wheels setup downloaded (hard links when possible: no copy).
for w in "$ROOT"/.deps/wheels/torch-2.13.0-*.whl "$ROOT"/.deps/wheels/mujoco-3.17.0-*.whl; do
  [[ -f "$w" ]] && { ln "$w" "$WORK/wheels/" 2>/dev/null || cp "$w" "$WORK/wheels/"; }
done

# The checkout's run, for the metrics comparison (before the checkout is hidden).
TINY=(--task dmc/cartpole-balance --seed 7
  --set run.total_env_steps=1200 --set run.threads=1 --set run.env_threads=1
  --set run.progress=false --set run.log_every=400 --set run.checkpoint_every=1200
  --set env.num_envs=2 --set env.action_repeat=4 --set 'network.actor.hidden=[32,32]'
  --set 'network.critic.hidden=[32]' --set sac.batch_size=32 --set sac.learning_starts=200
  --set sac.training_freq=8 --set eval.every=400 --set eval.episodes=1)
step "tiny seeded SAC run from the checkout build"
OMP_WAIT_POLICY=PASSIVE "$checkout_bin" train sac "${TINY[@]}" --out "$WORK/checkout-run" >"$WORK/checkout-run.log" 2>&1 \
  || { cat "$WORK/checkout-run.log" >&2; exit 1; }

hide=("$(readlink -f "$ROOT/.deps")" "$(readlink -f "$TARGET_DIR")")
step "in a private mount namespace, hiding ${hide[*]}"
unshare --mount --propagation private bash "$ROOT/tools/check_wheel_inside.sh" \
  "$WORK" "$(basename "$wheel")" "${hide[@]}" -- "${TINY[@]}"

step "comparing metrics.jsonl (timings aside): checkout build vs the wheel's CLI"
python3 - "$WORK/checkout-run/metrics.jsonl" "$WORK/wheel-run/metrics.jsonl" <<'PY'
import json, sys
def timing(key):
    """The wall-clock fields of a metrics row (wall_s, time_collect_s, ...)."""
    return key == "wall_s" or key.startswith("time_")
def rows(path):
    return [{k: v for k, v in json.loads(line).items() if not timing(k)} for line in open(path)]
a, b = rows(sys.argv[1]), rows(sys.argv[2])
dropped = sorted({k for line in open(sys.argv[1]) for k in json.loads(line)} - {k for r in a for k in r})
if a != b:
    sys.exit(f"metrics differ:\ncheckout {a}\nwheel    {b}")
print(f"[check-wheel] metrics.jsonl equal: {len(a)} rows, keys compared {sorted(a[0])}, "
      f"timing keys left out {dropped}", file=sys.stderr)
PY
rm -rf "$WORK"
step "OK: the wheel ($(du -h "$wheel" | cut -f1)) works with the checkout hidden"
