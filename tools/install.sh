#!/usr/bin/env bash
# `make install PREFIX=DIR`: a relocatable copy of s2v for a cluster's shared file system.
#
#   DIR/bin/s2v                     the binary (RUNPATH $ORIGIN/../lib/s2v/{mujoco,torch}/lib)
#   DIR/lib/s2v/mujoco/lib/         MuJoCo
#   DIR/lib/s2v/torch/lib/          libtorch (and libcudart/libcupti it loads)
#   DIR/lib/s2v/nvidia/*/lib/       libtorch's CUDA libraries, if `S2V_CUDA=1 make setup` installed
#                                   them (libtorch_cuda.so looks in $ORIGIN/../../nvidia)
#   DIR/lib/s2v/assets/             the model files (found relative to the binary)
#
# The folder can then be moved or copied anywhere and run from there; nothing in it points
# back at this checkout. An existing DIR/lib/s2v is replaced only if an earlier install made it
# (its .s2v-install marker); anything else there is refused, nothing changed.
# S2V_BIN overrides the binary (default: $CARGO_TARGET_DIR or target, /release/s2v).
# S2V_INSTALL_LINK=1 hard-links instead of copying where possible (the tests use it; the files
# are never written in place, so a link is as good as a copy on one file system).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEPS="$ROOT/.deps"
PREFIX="${1:-}"
[[ -n "$PREFIX" ]] || { echo "usage: $0 PREFIX   (or: make install PREFIX=DIR)" >&2; exit 2; }
BIN="${S2V_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/s2v}"

log() { printf '[install] %s\n' "$*" >&2; }
die() { log "error: $*"; exit 1; }

[[ -x "$BIN" ]] || die "$BIN not found; run \`make build\` first"
[[ -f "$DEPS/mujoco/lib/libmujoco.so" && -f "$DEPS/torch/lib/libtorch_cpu.so" && -d "$DEPS/assets" ]] \
  || die "$DEPS is incomplete; run \`make setup\` first"
readelf -d "$BIN" | grep -q 'RUNPATH.*\$ORIGIN/../lib/s2v/mujoco/lib' \
  || die "$BIN has no \$ORIGIN-relative RUNPATH (built before it was added?); rebuild with \`make build\`"

LIB="$PREFIX/lib/s2v"
if [[ -e "$LIB" && ! -f "$LIB/.s2v-install" ]]; then
  die "$LIB exists and was not made by this script; choose another PREFIX"
fi
if [[ -e "$PREFIX/bin/s2v" && ! -f "$LIB/.s2v-install" ]]; then
  die "$PREFIX/bin/s2v exists and was not installed by this script; choose another PREFIX"
fi

copy() { # copy SRC DEST_DIR: the tree SRC into DEST_DIR, symlinks kept
  mkdir -p "$2"
  if [[ "${S2V_INSTALL_LINK:-0}" == 1 ]]; then
    cp -a --link "$1" "$2/" 2>/dev/null || cp -a "$1" "$2/"
  else
    cp -a "$1" "$2/"
  fi
}

rm -rf "$LIB.new"
mkdir -p "$LIB.new"
copy "$DEPS/mujoco/lib" "$LIB.new/mujoco"
copy "$DEPS/torch/lib" "$LIB.new/torch"
copy "$DEPS/assets" "$LIB.new"
if [[ -d "$DEPS/nvidia" ]]; then
  copy "$DEPS/nvidia" "$LIB.new"
fi
printf '{"installed_by": "tools/install.sh", "from": "%s"}\n' "$ROOT" > "$LIB.new/.s2v-install"
rm -rf "$LIB"
mv "$LIB.new" "$LIB"
mkdir -p "$PREFIX/bin"
cp "$BIN" "$PREFIX/bin/s2v.new"
mv "$PREFIX/bin/s2v.new" "$PREFIX/bin/s2v"
log "s2v in $PREFIX/bin/s2v, its libraries and models in $LIB ($(du -sh "$LIB" | cut -f1))"
