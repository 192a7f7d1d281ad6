# The two commands a fresh machine needs: `make demo` and `make test`.
# Each first runs the idempotent setup (seconds once everything is installed).

CARGO ?= cargo

.PHONY: setup demo test build bench lint fixtures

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
