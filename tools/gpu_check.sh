#!/usr/bin/env bash
# One short check for a GPU machine (about 10 minutes): does the CUDA path really work?
#   1. a GPU is there and libtorch's CUDA libraries resolve (`S2V_CUDA=1 make setup` if not);
#   2. a tiny state SAC teacher and a DAgger student from it, on cuda and on cpu with the same
#      seeds: both devices must be recorded in meta.json and the CUDA runs must learn like the
#      CPU ones (final eval return within 25% of the CPU run's + 50, and well above random);
#   3. `s2v bench visual` on cpu and on cuda: BC updates/s of the paper's encoders, side by side.
# UNTESTED ON A GPU so far (written on a CPU-only machine; see docs/benchmarks.md). Exit 0 only
# if every check passed. Outputs go to $OUT (default /tmp/s2v-gpu-check-<pid>).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
S2V="${S2V:-${CARGO_TARGET_DIR:-$ROOT/target}/release/s2v}"
OUT="${OUT:-/tmp/s2v-gpu-check-$$}"
TASK=dmc/cartpole-balance
fail() { echo "gpu_check: FAILED: $*" >&2; exit 1; }

nvidia-smi -L || fail "nvidia-smi -L lists no GPU"
if [[ ! -f "$ROOT/.deps/stamps/torch_cuda" ]]; then
  (cd "$ROOT" && S2V_CUDA=1 make setup)
fi
if ldd "$ROOT/.deps/torch/lib/libtorch_cuda.so" | grep "not found"; then
  fail "libtorch_cuda.so misses the libraries above"
fi
[[ -x "$S2V" ]] || (cd "$ROOT" && make build)
mkdir -p "$OUT"

SAC_SETS=(--set run.total_env_steps=16000 --set run.threads=1 --set run.progress=false
  --set env.action_repeat=4 --set network.actor.hidden=[128,128] --set network.critic.hidden=[128,128]
  --set sac.batch_size=128 --set sac.learning_starts=2000 --set eval.every=4000 --set eval.episodes=5)
DAGGER_SETS=(--set run.total_env_steps=8000 --set run.threads=1 --set run.progress=false
  --set student.encoder=tiny --set env.num_envs=4 --set env.pixels.width=32 --set env.pixels.height=32
  --set dagger.n_collect=500 --set dagger.batch_size=64 --set dagger.buffer_size=20000
  --set dagger.learning_starts=500 --set eval.every=2000 --set eval.episodes=5)

final_return() { # the last evaluation's mean return of a run
  python3 -c 'import json,sys
rows=[json.loads(l) for l in open(sys.argv[1]+"/metrics.jsonl") if l.strip()]
print([r["eval_return"] for r in rows if r.get("eval_return") is not None][-1])' "$1"
}
device_of() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]+"/meta.json"))["runtime"]["device"])' "$1"; }

for dev in cpu cuda; do
  "$S2V" train sac --task $TASK --seed 0 --out "$OUT/sac-$dev" --set run.device=$dev "${SAC_SETS[@]}"
  "$S2V" train dagger --task $TASK --seed 0 --teacher "$OUT/sac-$dev" --out "$OUT/dagger-$dev" \
    --set run.device=$dev "${DAGGER_SETS[@]}"
done

status=0
for run in sac dagger; do
  cpu=$(final_return "$OUT/$run-cpu"); gpu=$(final_return "$OUT/$run-cuda")
  dev=$(device_of "$OUT/$run-cuda")
  printf '%-7s final eval return: cpu %8.1f  cuda %8.1f  (cuda run recorded device %s)\n' "$run" "$cpu" "$gpu" "$dev"
  [[ "$dev" == cuda* ]] || { echo "gpu_check: $run-cuda ran on $dev" >&2; status=1; }
  python3 -c 'import sys; c,g=map(float,sys.argv[1:]); sys.exit(0 if abs(g-c) <= 0.25*abs(c)+50 and g > 300 else 1)' "$cpu" "$gpu" \
    || { echo "gpu_check: $run on cuda does not learn like on cpu" >&2; status=1; }
done

echo "--- s2v bench visual (BC updates/s of the paper's encoders) ---"
"$S2V" bench visual --device cpu --threads 1 --updates 5 --steps 20 --repeats 1
"$S2V" bench visual --device cuda --threads 1 --updates 20 --steps 20 --repeats 1
[[ $status == 0 ]] && echo "gpu_check: all checks passed ($OUT)"
exit $status
