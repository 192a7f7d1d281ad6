#!/usr/bin/env bash
# Builds the relocatable `s2v` wheel (issue 31): the Python package, the CLI as its `s2v`
# console script, and the model files as package data, with one native library that finds
# libtorch and MuJoCo in the `torch==2.13.0` and `mujoco==3.17.0` wheels it depends on and
# nothing in this checkout. maturin builds it (no auditwheel of its own); the real auditwheel,
# pinned in tools/wheel-tools.txt, then gives it its manylinux tag.
#
# usage: tools/build_wheel.sh [OUT_DIR]   (default: $CARGO_TARGET_DIR or target, /wheels)
# Prints the path of the wheel on stdout; everything else goes to stderr.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEPS="$ROOT/.deps"
PYVENV="$DEPS/pyvenv-py"
TOOLS="$DEPS/wheeltools"
TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
OUT="${1:-$TARGET_DIR/wheels}"
ASSETS="$ROOT/crates/py/python/s2v/_assets"

log() { printf '[build-wheel] %s\n' "$*" >&2; }

[[ -x "$PYVENV/bin/maturin" ]] || { log "no $PYVENV/bin/maturin: run tools/setup.sh (make setup) first"; exit 1; }

# The wheel tools venv; its stamp is the hash of the pins, so a changed pin recreates it.
reqs="$ROOT/tools/wheel-tools.txt"
hash="$(sha256sum "$reqs" | cut -c1-16)"
if [[ ! -x "$TOOLS/bin/auditwheel" || "$(cat "$TOOLS/.stamp" 2>/dev/null)" != "$hash" ]]; then
  log "creating .deps/wheeltools from tools/wheel-tools.txt"
  rm -rf "$TOOLS"
  python3 -m venv "$TOOLS"
  "$TOOLS/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: \
    -r "$reqs" >&2
  printf '%s' "$hash" > "$TOOLS/.stamp"
fi

# The model files, from the same pinned upstream wheels as .deps/assets (their versions are
# the ones tools/setup.sh stamped).
wheel_of() {
  local name="$1" stamp="$2" version found
  version="$(cat "$DEPS/stamps/$stamp" 2>/dev/null)" || { log "no .deps/stamps/$stamp: run make setup"; exit 1; }
  found="$DEPS/wheels/${name}-${version}-py3-none-any.whl"
  [[ -f "$found" ]] || { log "missing $found: run make setup"; exit 1; }
  printf '%s' "$found"
}
PRELOAD="$ROOT/crates/py/python/s2v/_preload.json"
trap 'rm -rf "$ASSETS" "$PRELOAD"' EXIT
# What `import s2v` loads before its native library (see the loader below): package, file.
cat > "$PRELOAD" <<'JSON'
[["torch", "lib/libc10.so"], ["torch", "lib/libtorch_cpu.so"], ["mujoco", "libmujoco.so.3.17.0"]]
JSON
"$PYVENV/bin/python" "$ROOT/tools/stage_wheel_assets.py" "$ASSETS" \
  "$(wheel_of dm_control dm_control)" \
  "$(wheel_of gymnasium_robotics gymnasium_robotics)" \
  "$(wheel_of mani_skill2 mani_skill2)"

RAW="$OUT/raw"
rm -rf "$RAW"
mkdir -p "$RAW"
log "maturin build (release, stripped, relocatable)"
cd "$ROOT"
# S2V_WHEEL_RELOCATABLE: crates/py/build.rs leaves the checkout's .deps out of the RUNPATH.
# PYO3_BUILD_EXTENSION_MODULE: libpython is not linked in (maturin sets it too).
S2V_WHEEL_RELOCATABLE=1 PYO3_BUILD_EXTENSION_MODULE=1 "$PYVENV/bin/maturin" build --release \
  --strip --quiet --auditwheel skip -m crates/py/Cargo.toml -i "$PYVENV/bin/python" \
  --out "$RAW" >&2
raw_wheel="$(find "$RAW" -maxdepth 1 -name 's2v-*.whl' | head -n 1)"
[[ -n "$raw_wheel" ]] || { log "maturin produced no wheel in $RAW"; exit 1; }

# The loader (issue 31): the native library keeps no DT_NEEDED entry for libtorch or MuJoCo;
# `import s2v` loads them first, RTLD_GLOBAL, from the installed `torch` and `mujoco` packages
# (s2v/_preload.json, staged above), as `import torch` itself loads its global deps. So the
# wheel has no external library for auditwheel to graft or refuse, and `auditwheel show` names
# its manylinux tag, while torch and mujoco stay declared dependencies.
"$PYVENV/bin/python" - "$raw_wheel" "$TOOLS/bin/patchelf" "$ROOT" <<'PY' >&2
import base64, hashlib, os, subprocess, sys, tempfile, zipfile
wheel, patchelf, root = sys.argv[1:]
DROP = ["libtorch_cpu.so", "libc10.so", "libtorch.so", "libmujoco.so.3.17.0"]
with tempfile.TemporaryDirectory() as tmp:
    with zipfile.ZipFile(wheel) as z:
        infos = z.infolist()
        z.extractall(tmp)
    so = [i.filename for i in infos if i.filename.startswith("s2v/_native") and i.filename.endswith(".so")]
    if len(so) != 1:
        sys.exit(f"{wheel}: expected one s2v/_native*.so, found {so}")
    lib = os.path.join(tmp, so[0])
    needed = subprocess.run([patchelf, "--print-needed", lib], check=True, capture_output=True,
                            text=True).stdout.split()
    for name in DROP:
        if name in needed:
            subprocess.run([patchelf, "--remove-needed", name, lib], check=True)
    runpath = subprocess.run([patchelf, "--print-rpath", lib], check=True, capture_output=True,
                             text=True).stdout.strip()
    left = subprocess.run([patchelf, "--print-needed", lib], check=True, capture_output=True,
                          text=True).stdout.split()
    print(f"[build-wheel] {so[0]}: DT_NEEDED now {left}; RUNPATH {runpath}")
    # No checkout path may be left in the RUNPATH: the wheel must not read a checkout.
    if root in runpath or "/.deps" in runpath:
        sys.exit(f"[build-wheel] the RUNPATH names this checkout ({runpath}); not relocatable")
    record = next(i.filename for i in infos if i.filename.endswith(".dist-info/RECORD"))
    rows = []
    for i in infos:
        if i.filename == record or i.filename.endswith("/"):
            continue
        data = open(os.path.join(tmp, i.filename), "rb").read()
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        rows.append(f"{i.filename},sha256={digest},{len(data)}")
    rows.append(f"{record},,")
    with open(os.path.join(tmp, record), "w") as f:
        f.write("\n".join(rows) + "\n")
    out = wheel + ".part"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for i in infos:
            path = os.path.join(tmp, i.filename)
            if i.filename.endswith("/"):
                continue
            z.write(path, i.filename)
    os.replace(out, wheel)
PY

log "auditwheel repair (nothing to graft: it checks the symbols and sets the manylinux tag)"
find "$OUT" -maxdepth 1 -name 's2v-*.whl' -delete
PATH="$TOOLS/bin:$PATH" "$TOOLS/bin/auditwheel" repair -w "$OUT" "$raw_wheel" >&2
wheel="$(find "$OUT" -maxdepth 1 -name 's2v-*manylinux*.whl' | head -n 1)"
[[ -n "$wheel" ]] || { log "auditwheel gave no manylinux wheel in $OUT"; exit 1; }
rm -rf "$RAW"
log "wheel: $wheel ($(du -h "$wheel" | cut -f1))"
printf '%s\n' "$wheel"
