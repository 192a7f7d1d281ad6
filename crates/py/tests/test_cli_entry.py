"""The package's CLI (`python -m s2v` / the `s2v` console script, which run the native CLI in
the Python process) behaves as the `s2v` binary: same output, same exit statuses, and Ctrl-C
still checkpoints a training run and exits 130."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import run_cli


def package_cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    return subprocess.run([sys.executable, "-m", "s2v", *args], capture_output=True, text=True,
                          env=env, **kwargs)


def test_envs_output_equals_the_binary(s2v_bin):
    out = package_cli("envs")
    assert out.returncode == 0, out.stderr
    assert out.stdout == run_cli(s2v_bin, "envs")


def test_exit_statuses_are_the_binary(s2v_bin, tmp_path):
    assert package_cli("--version").returncode == 0
    assert package_cli("--no-such-flag").returncode == 2  # usage error, as clap's
    bad = package_cli("rollout", "--task", "nope/x", "--steps", "1", "--out", str(tmp_path / "r"))
    assert bad.returncode == 1 and "unknown task 'nope/x'" in bad.stderr


def test_sigint_checkpoints_and_exits_130(tmp_path):
    out: Path = tmp_path / "run"
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    args = ["train", "sac", "--task", "dmc/cartpole-balance", "--seed", "0", "--out", str(out),
            "--set", "run.total_env_steps=500000", "--set", "run.progress=false"]
    proc = subprocess.Popen([sys.executable, "-m", "s2v", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    while not (out / "metrics.jsonl").is_file() and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr)
    assert "resume with" in stdout + stderr
    assert any((out / "checkpoints").iterdir())
