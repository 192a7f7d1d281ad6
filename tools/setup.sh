#!/usr/bin/env bash
# One-command, idempotent setup for a fresh machine.
#
# Installs, pinned:
#   - Debian GL packages for headless EGL on Mesa llvmpipe;
#   - MuJoCo 3.17.0's shared library and headers, from the PyPI `mujoco` wheel;
#   - the MJCF model files shipped in the `dm-control` and `gymnasium-robotics` wheels and the
#     robot descriptions (URDF + meshes) of `mani-skill2` (unpacked, never pip-installed);
#   - libtorch 2.13.0 (the version `tch 0.26` requires) from the PyPI `torch` wheel, and with
#     S2V_CUDA=1 (or a GPU that `nvidia-smi -L` lists) the CUDA libraries it declares;
#   - a Python venv in .deps/pyvenv with `tensorboard`, which the tests use to read back the
#     event files s2v writes (tools/tb_readback.py).
#   - a second venv, .deps/pyvenv-py, with maturin, gymnasium, torch, stable-baselines3, pandas
#     and pytest (crates/py/requirements-test.txt), which builds and tests the `s2v` wheel;
# Everything lands in the git-ignored `.deps/` folder next to this repository's root.
# A second run finds every stamp in place and returns in well under a second.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEPS="$ROOT/.deps"
WHEELS="$DEPS/wheels"
PYTHON="${PYTHON:-python3}"

MUJOCO_VERSION=3.17.0
DM_CONTROL_VERSION=1.0.50
GYMNASIUM_ROBOTICS_VERSION=1.2.3
MANI_SKILL2_VERSION=0.5.3
TORCH_VERSION=2.13.0
TENSORBOARD_VERSION=2.21.0
APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri)

log() { printf '[setup] %s\n' "$*" >&2; }

# A stamp records the exact version a step installed, so a version bump re-runs it.
stamp_ok() { [[ -f "$DEPS/stamps/$1" && "$(cat "$DEPS/stamps/$1")" == "$2" ]]; }
stamp_set() { mkdir -p "$DEPS/stamps"; printf '%s' "$2" > "$DEPS/stamps/$1"; }

# Downloads one wheel (no dependencies) into .deps/wheels and prints its path.
fetch_wheel() {
  local spec="$1" platform_args=("${@:2}")
  mkdir -p "$WHEELS"
  local name="${spec%%==*}" version="${spec##*==}"
  local pattern="${name//-/_}-${version}-*.whl"
  local found
  found=$(find "$WHEELS" -maxdepth 1 -name "$pattern" | head -n 1)
  if [[ -z "$found" ]]; then
    log "downloading $spec from PyPI"
    "$PYTHON" -m pip download --quiet --no-deps --only-binary=:all: "${platform_args[@]}" -d "$WHEELS" "$spec" >&2
    found=$(find "$WHEELS" -maxdepth 1 -name "$pattern" | head -n 1)
  fi
  [[ -n "$found" ]] || { log "could not download $spec"; exit 1; }
  printf '%s' "$found"
}

# Extracts the members of a wheel under `prefix` into `dest`, dropping `strip` from their paths.
unpack() {
  local wheel="$1" prefix="$2" strip="$3" dest="$4"
  "$PYTHON" - "$wheel" "$prefix" "$strip" "$dest" <<'PY'
import os, sys, zipfile, shutil
wheel, prefix, strip, dest = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    for info in z.infolist():
        name = info.filename
        if not name.startswith(prefix) or name.endswith("/"):
            continue
        out = os.path.join(dest, name[len(strip):])
        os.makedirs(os.path.dirname(out), exist_ok=True)
        with z.open(info) as src, open(out + ".part", "wb") as dst:
            shutil.copyfileobj(src, dst)
        os.replace(out + ".part", out)
        mode = (info.external_attr >> 16) & 0o777
        if mode:
            os.chmod(out, mode)
PY
}

install_apt() {
  local missing=()
  for p in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if ((${#missing[@]})); then
    log "installing Debian packages: ${missing[*]}"
    local sudo=""
    [[ $(id -u) -eq 0 ]] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
}

MANYLINUX=(--platform manylinux_2_28_x86_64 --python-version 3.11 --implementation cp --abi cp311)

install_mujoco() {
  stamp_ok mujoco "$MUJOCO_VERSION" && [[ -f "$DEPS/mujoco/lib/libmujoco.so" ]] && return
  local wheel
  wheel=$(fetch_wheel "mujoco==$MUJOCO_VERSION" "${MANYLINUX[@]}")
  rm -rf "$DEPS/mujoco"
  unpack "$wheel" "mujoco/libmujoco.so" "mujoco/" "$DEPS/mujoco/lib"
  unpack "$wheel" "mujoco/include/" "mujoco/" "$DEPS/mujoco"
  ln -sf "libmujoco.so.$MUJOCO_VERSION" "$DEPS/mujoco/lib/libmujoco.so"
  stamp_set mujoco "$MUJOCO_VERSION"
  log "MuJoCo $MUJOCO_VERSION in .deps/mujoco"
}

install_models() {
  if ! stamp_ok dm_control "$DM_CONTROL_VERSION"; then
    local wheel
    wheel=$(fetch_wheel "dm-control==$DM_CONTROL_VERSION")
    rm -rf "$DEPS/assets/dm_control"
    unpack "$wheel" "dm_control/suite/" "dm_control/suite/" "$DEPS/assets/dm_control"
    find "$DEPS/assets/dm_control" -name '*.py' -delete
    stamp_set dm_control "$DM_CONTROL_VERSION"
    log "dm_control $DM_CONTROL_VERSION models in .deps/assets/dm_control"
  fi
  if ! stamp_ok gymnasium_robotics "$GYMNASIUM_ROBOTICS_VERSION"; then
    local wheel
    wheel=$(fetch_wheel "gymnasium-robotics==$GYMNASIUM_ROBOTICS_VERSION")
    rm -rf "$DEPS/assets/gymnasium_robotics"
    unpack "$wheel" "gymnasium_robotics/envs/assets/" "gymnasium_robotics/envs/assets/" "$DEPS/assets/gymnasium_robotics"
    stamp_set gymnasium_robotics "$GYMNASIUM_ROBOTICS_VERSION"
    log "gymnasium-robotics $GYMNASIUM_ROBOTICS_VERSION models in .deps/assets/gymnasium_robotics"
  fi
  if ! stamp_ok mani_skill2 "$MANI_SKILL2_VERSION"; then
    local wheel
    wheel=$(fetch_wheel "mani-skill2==$MANI_SKILL2_VERSION")
    rm -rf "$DEPS/assets/mani_skill2"
    # Robot descriptions only (URDF/SRDF + meshes); s2v generates its MJCF from them.
    unpack "$wheel" "mani_skill2/assets/descriptions/" "mani_skill2/assets/" "$DEPS/assets/mani_skill2"
    stamp_set mani_skill2 "$MANI_SKILL2_VERSION"
    log "mani-skill2 $MANI_SKILL2_VERSION robot descriptions in .deps/assets/mani_skill2"
  fi
}

install_torch() {
  stamp_ok torch "$TORCH_VERSION" && [[ -f "$DEPS/torch/lib/libtorch_cpu.so" ]] && return
  local wheel
  wheel=$(fetch_wheel "torch==$TORCH_VERSION" "${MANYLINUX[@]}")
  rm -rf "$DEPS/torch"
  log "unpacking libtorch from $(basename "$wheel") (about a minute)"
  unpack "$wheel" "torch/lib/" "torch/" "$DEPS/torch"
  unpack "$wheel" "torch/include/" "torch/" "$DEPS/torch"
  unpack "$wheel" "torch/share/" "torch/" "$DEPS/torch"
  stamp_set torch "$TORCH_VERSION"
  log "libtorch $TORCH_VERSION in .deps/torch"
}

# libtorch_cpu.so itself needs libcudart and libcupti at load time (the wheel is a CUDA build);
# the two small nvidia wheels that ship them are enough for the CPU path. The CUDA path needs
# the rest of torch's nvidia-* dependencies (cuBLAS, cuDNN, ...): install_torch_cuda below.
CUDA_RUNTIME_VERSION=13.0.96
CUDA_CUPTI_VERSION=13.0.85
install_torch_cuda_runtime() {
  local stamp="$CUDA_RUNTIME_VERSION/$CUDA_CUPTI_VERSION"
  stamp_ok torch_cuda_runtime "$stamp" && [[ -f "$DEPS/torch/lib/libcudart.so.13" ]] \
    && [[ -f "$DEPS/torch/lib/libcupti.so.13" ]] && return
  local platforms=(--platform manylinux_2_28_x86_64 --platform manylinux_2_25_x86_64
    --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64
    --python-version 3.11 --implementation cp --abi cp311)
  local runtime cupti
  runtime=$(fetch_wheel "nvidia-cuda-runtime==$CUDA_RUNTIME_VERSION" "${platforms[@]}")
  cupti=$(fetch_wheel "nvidia-cuda-cupti==$CUDA_CUPTI_VERSION" "${platforms[@]}")
  unpack "$runtime" "nvidia/cu13/lib/libcudart.so.13" "nvidia/cu13/" "$DEPS/torch"
  unpack "$cupti" "nvidia/cu13/lib/libcupti.so.13" "nvidia/cu13/" "$DEPS/torch"
  stamp_set torch_cuda_runtime "$stamp"
  log "CUDA runtime $CUDA_RUNTIME_VERSION and CUPTI $CUDA_CUPTI_VERSION in .deps/torch/lib"
}

# The CUDA path: every library libtorch_cuda.so needs, from the nvidia-* wheels the torch wheel
# declares (its Requires-Dist pins cudnn, cusparselt, nccl and nvshmem exactly, and
# cuda-toolkit[cublas,cudart,cufft,cufile,cupti,curand,cusolver,cusparse,nvjitlink,nvrtc,nvtx]
# ==13.0.3, whose extras name the rest as `==X.*`; the versions below are the ones those
# resolve to, nvjitlink at its floor, the 13.0 toolkit's own). Their `nvidia/<pkg>/lib`
# folders are unpacked into .deps/nvidia, which is where libtorch_cuda.so's own RPATH
# ($ORIGIN/../../nvidia/...) looks. About 3 GB; installed only with S2V_CUDA=1 or when
# `nvidia-smi -L` finds a GPU (S2V_CUDA=0 turns it off either way).
TORCH_CUDA_TOOLKIT_VERSION=13.0.3
TORCH_CUDA_WHEELS=(
  nvidia-cublas==13.1.1.3
  nvidia-cuda-nvrtc==13.0.88
  nvidia-cuda-runtime==13.0.96
  nvidia-cuda-cupti==13.0.85
  nvidia-cufft==12.0.0.61
  nvidia-cufile==1.15.1.6
  nvidia-curand==10.4.0.35
  nvidia-cusolver==12.0.4.66
  nvidia-cusparse==12.6.3.3
  nvidia-nvjitlink==13.0.88
  nvidia-nvtx==13.0.85
  nvidia-cudnn-cu13==9.20.0.48
  nvidia-cusparselt-cu13==0.8.1
  nvidia-nccl-cu13==2.29.7
  nvidia-nvshmem-cu13==3.4.5
)
NVIDIA_PLATFORMS=(--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64
  --platform manylinux_2_25_x86_64 --platform manylinux_2_18_x86_64
  --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64
  --platform manylinux_2_12_x86_64 --platform manylinux2010_x86_64
  --python-version 3.11 --implementation cp --abi cp311)

want_cuda() {
  case "${S2V_CUDA:-}" in
    1) return 0 ;;
    0) return 1 ;;
    "") command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1 ;;
    *) log "S2V_CUDA=$S2V_CUDA: use 1 (install the CUDA libraries) or 0 (never)"; exit 1 ;;
  esac
}

# The pins above must be the torch wheel's own: a torch bump without them is an error here.
check_torch_cuda_pins() {
  local wheel
  wheel=$(fetch_wheel "torch==$TORCH_VERSION" "${MANYLINUX[@]}")
  "$PYTHON" - "$wheel" "$TORCH_CUDA_TOOLKIT_VERSION" "${TORCH_CUDA_WHEELS[@]}" <<'PY'
import re, sys, zipfile
wheel, toolkit, pins = sys.argv[1], sys.argv[2], dict(p.split("==") for p in sys.argv[3:])
with zipfile.ZipFile(wheel) as z:
    meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
    lines = [l[len("Requires-Dist: "):] for l in z.read(meta).decode().splitlines()
             if l.startswith("Requires-Dist: ")]
bad = []
for req in lines:
    m = re.match(r"([A-Za-z0-9_.-]+)(\[[^\]]*\])?==([^;\s]+)", req)
    if not m:
        continue
    name, version = m.group(1).lower(), m.group(3)
    if name == "cuda-toolkit" and version != toolkit:
        bad.append(f"cuda-toolkit=={version} (setup.sh has {toolkit})")
    elif name.startswith("nvidia-") and pins.get(name) != version:
        bad.append(f"{name}=={version} (setup.sh has {pins.get(name)})")
if bad:
    sys.exit(f"[setup] {wheel} declares other CUDA pins than tools/setup.sh: " + ", ".join(bad))
PY
}

install_torch_cuda() {
  local stamp="${TORCH_CUDA_WHEELS[*]}"
  stamp_ok torch_cuda "$stamp" && [[ -d "$DEPS/nvidia" ]] && return
  check_torch_cuda_pins
  log "installing libtorch's CUDA libraries (${#TORCH_CUDA_WHEELS[@]} nvidia-* wheels, about 3 GB) into .deps/nvidia"
  local spec wheel
  for spec in "${TORCH_CUDA_WHEELS[@]}"; do
    wheel=$(fetch_wheel "$spec" "${NVIDIA_PLATFORMS[@]}")
    # Shared libraries only (nvidia/<pkg>/lib/...), at the wheel's own relative paths.
    "$PYTHON" - "$wheel" "$DEPS" <<'PY'
import os, shutil, sys, zipfile
wheel, dest = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    for info in z.infolist():
        parts = info.filename.split("/")
        if len(parts) < 4 or parts[0] != "nvidia" or parts[2] != "lib" or info.filename.endswith("/"):
            continue
        out = os.path.join(dest, info.filename)
        os.makedirs(os.path.dirname(out), exist_ok=True)
        with z.open(info) as src, open(out + ".part", "wb") as dst:
            shutil.copyfileobj(src, dst)
        os.replace(out + ".part", out)
        os.chmod(out, ((info.external_attr >> 16) & 0o777) or 0o755)
PY
  done
  local missing
  missing=$(ldd "$DEPS/torch/lib/libtorch_cuda.so" | grep "not found" || true)
  if [[ -n "$missing" ]]; then
    log "libtorch_cuda.so still misses libraries after the CUDA install:"
    printf '%s\n' "$missing" >&2
    exit 1
  fi
  stamp_set torch_cuda "$stamp"
  log "CUDA libraries in .deps/nvidia; ldd .deps/torch/lib/libtorch_cuda.so finds every library"
}

# The test tooling venv. Its stamp holds the pinned version, so a bump recreates it.
install_pyvenv() {
  local venv="$DEPS/pyvenv" spec="tensorboard==$TENSORBOARD_VERSION"
  stamp_ok pyvenv "$spec" && [[ -x "$venv/bin/python" ]] && return
  log "creating .deps/pyvenv with $spec"
  rm -rf "$venv"
  # `python3 -m venv` needs ensurepip, which Debian packages separately.
  if ! "$PYTHON" -c "import ensurepip" 2>/dev/null; then
    APT_PACKAGES=(python3-venv)
    install_apt
  fi
  "$PYTHON" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: "$spec" >&2
  "$venv/bin/python" -c "from tensorboard.backend.event_processing import event_accumulator"
  stamp_set pyvenv "$spec"
  log "$spec in .deps/pyvenv"
}

# --- Python package tests (issue 20): the venv that builds the `s2v` wheel and runs its tests.
# Its own name, so the tensorboard venv above stays as it is. The stamp is the hash of the
# pinned requirements file, so changing a pin recreates it. torch comes from PyPI with its
# nvidia-* dependency wheels (measured: ~2.6 GB in ~40 s here, ~2 min installed); the torch
# wheel itself is taken from .deps/wheels when it is there.
install_pyvenv_py() {
  local venv="$DEPS/pyvenv-py" reqs="$ROOT/crates/py/requirements-test.txt" hash
  hash="$(sha256sum "$reqs" | cut -c1-16)-no-triton"
  stamp_ok pyvenv_py "$hash" && [[ -x "$venv/bin/python" ]] && return
  log "creating .deps/pyvenv-py from crates/py/requirements-test.txt (a few minutes: torch)"
  rm -rf "$venv"
  if ! "$PYTHON" -c "import ensurepip" 2>/dev/null; then
    APT_PACKAGES=(python3-venv)
    install_apt
  fi
  "$PYTHON" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: \
    --find-links "$WHEELS" -r "$reqs" >&2
  # triton (torch's GPU kernel compiler, unused on the CPU) bundles its own LLVM, which crashes
  # the process when it is loaded after Mesa llvmpipe's LLVM (an s2v pixel env renders through
  # it); torch runs without triton.
  "$venv/bin/python" -m pip uninstall --quiet --disable-pip-version-check -y triton >&2
  "$venv/bin/python" -c "import torch, gymnasium, stable_baselines3, pandas, pytest"
  stamp_set pyvenv_py "$hash"
  log "Python test venv in .deps/pyvenv-py"
}
# --- end Python package tests

main() {
  install_apt
  install_mujoco
  install_models
  install_pyvenv
  if [[ "${S2V_SKIP_PYTHON_TESTS:-0}" != 1 ]]; then install_pyvenv_py; fi
  if [[ "${S2V_SKIP_TORCH:-0}" != 1 ]]; then
    install_torch
    install_torch_cuda_runtime
    if want_cuda; then install_torch_cuda; fi
  fi
}

main "$@"
