#!/usr/bin/env bash
# The Python half of `make test` (issue 20): builds the `s2v` wheel (crates/py) with maturin
# from the test venv that tools/setup.sh made, installs it into that venv, and runs pytest on
# crates/py/tests against it and the release `s2v` binary (for the CLI comparisons).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.deps/pyvenv-py"
CARGO="${CARGO:-cargo}"

if [[ "${S2V_SKIP_PYTHON_TESTS:-0}" == 1 ]]; then
  echo "SKIPPED: Python package tests (S2V_SKIP_PYTHON_TESTS=1)"
  exit 0
fi
[[ -x "$VENV/bin/python" ]] || { echo "no $VENV: run tools/setup.sh (make setup) first" >&2; exit 1; }

cd "$ROOT"
TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
WHEELS="$TARGET_DIR/wheels-py"
rm -rf "$WHEELS"
# `--auditwheel skip`: the extension keeps its rpath to this checkout's .deps/mujoco (as the
# s2v binaries do) instead of bundling libmujoco, and finds the model files in .deps too, so
# the wheel is for this checkout (S2V_DEPS_DIR points it at another .deps). The wheel for other
# machines is tools/build_wheel.sh's (`make wheel`, checked by `make check-wheel`).
# maturin sets PYO3_BUILD_EXTENSION_MODULE itself; said here too so the build never links
# libpython into the extension whatever maturin version runs.
PYO3_BUILD_EXTENSION_MODULE=1 "$VENV/bin/maturin" build --release --quiet \
  --auditwheel skip -m crates/py/Cargo.toml -i "$VENV/bin/python" --out "$WHEELS" >&2
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
  --force-reinstall "$WHEELS"/s2v-*.whl
"$CARGO" build --release --quiet -p s2v-cli
export S2V_BIN="$TARGET_DIR/release/s2v"
cd "$ROOT/crates/py/tests"
exec "$VENV/bin/python" -m pytest -q -p no:cacheprovider "$@"
