"""Shared fixtures of the `s2v` Python package tests: the release `s2v` binary (for the CLI
comparisons) and tiny trained runs (a SAC teacher and a DAgger student), made once per session
in a temporary folder (never in the work tree)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

TASK = "dmc/cartpole-balance"


@pytest.fixture(scope="session")
def s2v_bin() -> str:
    path = os.environ.get("S2V_BIN")
    if not path or not Path(path).is_file():
        pytest.fail("S2V_BIN must name the release s2v binary (tools/test_python.sh sets it)")
    return path


def run_cli(s2v_bin: str, *args: str) -> str:
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    out = subprocess.run([s2v_bin, *args], capture_output=True, text=True, env=env)
    assert out.returncode == 0, f"s2v {' '.join(args)} failed:\n{out.stdout}\n{out.stderr}"
    return out.stdout


def eval_json(stdout: str) -> dict:
    """The JSON document `s2v eval` prints (lines after it, e.g. `wrote ...`, ignored)."""
    start = stdout.index("{")
    return json.JSONDecoder().raw_decode(stdout[start:])[0]


TINY_SAC = [
    "run.total_env_steps=1200",
    "run.threads=1",
    "run.env_threads=1",
    "run.progress=false",
    "run.log_every=400",
    "run.checkpoint_every=1200",
    "env.num_envs=2",
    "env.action_repeat=4",
    "network.actor.hidden=[32,32]",
    "network.actor.layer_norm=true",
    "network.critic.hidden=[32]",
    "sac.batch_size=32",
    "sac.learning_starts=200",
    "sac.training_freq=8",
    "eval.every=400",
    "eval.episodes=1",
]


@pytest.fixture(scope="session")
def runs_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("s2v-runs")


@pytest.fixture(scope="session")
def sac_run(s2v_bin, runs_root) -> Path:
    out = runs_root / "sac"
    args = ["train", "sac", "--task", TASK, "--seed", "1", "--out", str(out)]
    for s in TINY_SAC:
        args += ["--set", s]
    run_cli(s2v_bin, *args)
    return out


@pytest.fixture(scope="session")
def dagger_run(s2v_bin, runs_root, sac_run) -> Path:
    out = runs_root / "dagger"
    sets = [
        "run.total_env_steps=400",
        "run.threads=1",
        "run.env_threads=1",
        "run.progress=false",
        "run.log_every=200",
        "run.checkpoint_every=400",
        "env.num_envs=2",
        "env.pixels.width=16",
        "env.pixels.height=16",
        "env.pixels.frame_stack=2",
        "eval.every=200",
        "eval.episodes=1",
        'student.encoder="tiny"',
        "student.head.hidden=[16]",
        "dagger.n_collect=32",
        "dagger.batch_size=16",
        "dagger.learning_starts=32",
        "dagger.buffer_size=2000",
    ]
    args = ["train", "dagger", "--task", TASK, "--teacher", str(sac_run), "--seed", "2", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    run_cli(s2v_bin, *args)
    return out


@pytest.fixture(scope="session")
def drqv2_run(s2v_bin, tmp_path_factory) -> Path:
    """A tiny DrQ-v2 run (in its own folder: `load_runs` tests count the runs of runs_root):
    its actor has DrQ-v2's own encoder (no linear layer) and trunk."""
    out = tmp_path_factory.mktemp("s2v-drqv2") / "drqv2"
    sets = [
        "run.total_env_steps=400",
        "run.threads=1",
        "run.env_threads=1",
        "run.progress=false",
        "run.log_every=200",
        "run.checkpoint_every=400",
        "env.num_envs=2",
        "env.pixels.width=20",
        "env.pixels.height=20",
        "env.pixels.frame_stack=2",
        "eval.every=200",
        "eval.episodes=1",
        "actor.trunk=8",
        "actor.head.hidden=[16]",
        "critic_features=8",
        "critic.hidden=[16]",
        "drq.batch_size=16",
        "drq.learning_starts=100",
        "drq.buffer_size=2000",
    ]
    args = ["train", "drqv2", "--task", TASK, "--seed", "3", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    run_cli(s2v_bin, *args)
    return out
