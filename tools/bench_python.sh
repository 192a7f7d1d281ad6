#!/usr/bin/env bash
# Python benchmark of issue 20 (tools/bench_python.py): makes the bench venv .deps/pyvenv-bench
# (dm-control 1.0.50 with MuJoCo 3.17.0, as s2v uses, and Gymnasium from PyPI, pinned; EnvPool tried, left out if it does not
# install), builds and installs the `s2v` wheel into it, and runs the benchmark. Not part of
# `make test` (timings never go in tests). Usage: tools/bench_python.sh [bench_python.py args]
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_VENV="$ROOT/.deps/pyvenv-py"
VENV="$ROOT/.deps/pyvenv-bench"
PYTHON="${PYTHON:-python3}"
SPECS=(dm-control==1.0.50 mujoco==3.17.0 gymnasium==1.4.0 numpy==2.4.6)
ENVPOOL=envpool==1.2.5

[[ -x "$BUILD_VENV/bin/maturin" ]] || { echo "no $BUILD_VENV: run tools/setup.sh first" >&2; exit 1; }
stamp="$VENV/.s2v-bench-specs"
if [[ ! -x "$VENV/bin/python" || "$(cat "$stamp" 2>/dev/null)" != "${SPECS[*]} $ENVPOOL" ]]; then
  rm -rf "$VENV"
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: "${SPECS[@]}"
  if ! "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: \
      "$ENVPOOL" "${SPECS[@]}" > "$VENV/envpool-install.log" 2>&1; then
    echo "[bench] $ENVPOOL did not install here (see $VENV/envpool-install.log); benchmarking without it" >&2
  fi
  printf '%s' "${SPECS[*]} $ENVPOOL" > "$stamp"
fi
cd "$ROOT"
WHEELS="${CARGO_TARGET_DIR:-$ROOT/target}/wheels-bench"
rm -rf "$WHEELS"
PYO3_BUILD_EXTENSION_MODULE=1 "$BUILD_VENV/bin/maturin" build --release --quiet --auditwheel skip \
  -m crates/py/Cargo.toml -i "$VENV/bin/python" --out "$WHEELS" >&2
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --force-reinstall "$WHEELS"/s2v-*.whl
exec "$VENV/bin/python" "$ROOT/tools/bench_python.py" "$@"
