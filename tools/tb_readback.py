#!/usr/bin/env python3
"""Reads the TensorBoard event files of a directory with TensorBoard's own loader and prints
their scalars as JSON: {"tag": [[step, wall_time, value], ...], ...}.

Used by crates/learn/tests/tensorboard.rs to check s2v's hand-written event files (records,
checksums, protobuf fields) against the real reader; run it with the interpreter of the venv
that `make setup` creates: .deps/pyvenv/bin/python tools/tb_readback.py RUN_DIR
"""
import json
import sys

from tensorboard.backend.event_processing import event_accumulator


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: tb_readback.py EVENT_DIR", file=sys.stderr)
        return 2
    acc = event_accumulator.EventAccumulator(
        sys.argv[1], size_guidance={event_accumulator.SCALARS: 0}
    )
    acc.Reload()
    scalars = {
        tag: [[e.step, e.wall_time, e.value] for e in acc.Scalars(tag)]
        for tag in acc.Tags()["scalars"]
    }
    json.dump(scalars, sys.stdout, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
