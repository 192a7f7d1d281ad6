"""The `s2v` console script of the wheel: the native CLI (crates/cli), run in this process by
`s2v._native.cli_main`, so the wheel carries one native library and no second executable."""

from __future__ import annotations

import os
import shutil
import signal
import sys

# What the `s2v` binary's re-exec sets (crates/learn/src/runtime.rs, `ensure_passive_omp`).
_OMP_POLICY_SET_BY_S2V = "S2V_OMP_WAIT_POLICY_ADDED"


def _self_command() -> str | None:
    """The command that re-runs this CLI (for `compare`'s trainers): this script when it was
    started as one, else `s2v` on PATH."""
    script = os.path.abspath(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    if script and os.path.isfile(script) and os.access(script, os.X_OK):
        return script
    return shutil.which("s2v")


def main() -> None:
    # libgomp (loaded with libtorch when `s2v._native` is imported, so before this runs) reads
    # OMP_WAIT_POLICY once; spinning OpenMP threads collapse throughput when another process
    # holds a core. As the binary does: re-execute once with PASSIVE unless the user chose.
    if "OMP_WAIT_POLICY" not in os.environ:
        env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", **{_OMP_POLICY_SET_BY_S2V: "1"})
        if os.path.basename(sys.argv[0]) == "__main__.py":  # `python -m s2v ...`
            command = [sys.executable, "-m", "s2v", *sys.argv[1:]]
        else:
            command = [sys.executable, *sys.argv]
        try:
            os.execve(sys.executable, command, env)
        except OSError as e:
            print(f"warning: could not re-execute with OMP_WAIT_POLICY=PASSIVE: {e}", file=sys.stderr)
    # The CLI installs its own SIGINT/SIGTERM handlers (checkpoint, then exit 128 + signal);
    # Python's SIGINT handler would turn the same Ctrl-C into a KeyboardInterrupt afterwards.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from . import _native

    argv = ["s2v", *sys.argv[1:]]
    code = _native.cli_main(argv, _self_command())
    # Output the CLI wrote went straight to the file descriptors; nothing is buffered here.
    sys.exit(code)


if __name__ == "__main__":
    main()
