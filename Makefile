# The two commands a fresh machine needs: `make demo` and `make test`.
# Each first runs the idempotent setup (seconds once everything is installed).

CARGO ?= cargo

.PHONY: setup demo test build bench lint fixtures install wheel check-wheel

setup:
	@tools/setup.sh

build: setup
	$(CARGO) build --release -p s2v-cli

demo: build
	./target/release/s2v demo

# Rust tests, then the `s2v` Python package: its wheel built and its pytest suite run
# (tools/test_python.sh).
test: setup
	$(CARGO) test --workspace --release
	CARGO="$(CARGO)" tools/test_python.sh

bench: build
	./target/release/s2v bench env

lint: setup
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

# A relocatable copy (bin/ + lib/s2v/) for a shared file system: make install PREFIX=/shared/s2v
install: build
	@test -n "$(PREFIX)" || { echo "usage: make install PREFIX=DIR" >&2; exit 2; }
	tools/install.sh "$(PREFIX)"

# The relocatable `s2v` wheel (Python API + CLI + model files; torch and mujoco as its
# dependencies), tagged manylinux by auditwheel: target/wheels/s2v-*.whl.
wheel: setup
	tools/build_wheel.sh

# That wheel installed with pip into a new venv with this checkout hidden, and exercised
# (tools/check_wheel.sh). Separate from `make test`: the install alone brings ~3 GB of torch.
check-wheel: setup
	CARGO="$(CARGO)" tools/check_wheel.sh
