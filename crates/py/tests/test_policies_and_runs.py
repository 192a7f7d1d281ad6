"""Trained s2v checkpoints as torch modules give `s2v eval`'s actions (same returns on the
same evaluation episodes), and `load_runs` reads every run's metrics rows."""

from __future__ import annotations

import json
import struct
import sys

import numpy as np
import pytest
import torch

import s2v
from conftest import TASK, eval_json, run_cli


def _python_eval(policy, episodes: int, seed: int) -> list[float]:
    """`s2v eval`'s protocol (crates/learn/src/eval.rs) from Python: env i of a vector env
    seeded `seed` runs one episode with the deterministic policy."""
    envs = s2v.make_vec(policy.task, episodes, seed=seed, threads=1, **policy.env_kwargs)
    obs, _ = envs.reset(seed=seed)
    returns = [None] * episodes
    with torch.no_grad():
        while any(r is None for r in returns):
            if isinstance(obs, dict):
                actions = policy(torch.from_numpy(obs["rgb"]), None if "depth" not in obs else torch.from_numpy(obs["depth"]))
            else:
                actions = policy(torch.from_numpy(obs))
            obs, _, _, _, info = envs.step(actions.numpy())
            if "_episode" in info:
                for i in np.flatnonzero(info["_episode"]):
                    if returns[i] is None:
                        returns[i] = float(info["episode"]["r"][i])
    return returns


def test_sac_teacher_matches_s2v_eval(s2v_bin, sac_run):
    policy = s2v.load_policy(sac_run)
    assert isinstance(policy, torch.nn.Module) and policy.task == TASK
    cli = eval_json(run_cli(s2v_bin, "eval", "--checkpoint", str(sac_run), "--episodes", "3", "--seed", "11"))
    ours = _python_eval(policy, 3, 11)
    np.testing.assert_allclose(ours, cli["eval"]["returns"], rtol=1e-5, atol=1e-6)
    # The trained actor is not a constant: different states, different actions.
    a = policy(torch.randn(8, policy.sidecar["state_dim"]))
    assert a.shape == (8, 1) and a.std() > 1e-4 and a.abs().max() <= 1.0


def test_dagger_student_matches_s2v_eval(s2v_bin, dagger_run):
    policy = s2v.load_policy(dagger_run)
    assert policy.sidecar["kind"] == "dagger_student"
    assert policy.env_kwargs["frame_stack"] == 2 and policy.env_kwargs["size"] == (16, 16)
    cli = eval_json(run_cli(s2v_bin, "eval", "--checkpoint", str(dagger_run), "--episodes", "2", "--seed", "4"))
    ours = _python_eval(policy, 2, 4)
    np.testing.assert_allclose(ours, cli["eval"]["returns"], rtol=1e-5, atol=1e-6)


def test_drqv2_actor_matches_s2v_eval(s2v_bin, drqv2_run):
    policy = s2v.load_policy(drqv2_run)
    assert policy.sidecar["kind"] == "drqv2_actor"
    assert policy.sidecar["policy"]["policy"]["encoder"] == "drqv2"
    assert policy.trunk is not None and policy.env_kwargs["size"] == (20, 20)
    cli = eval_json(run_cli(s2v_bin, "eval", "--checkpoint", str(drqv2_run), "--episodes", "2", "--seed", "4"))
    ours = _python_eval(policy, 2, 4)
    np.testing.assert_allclose(ours, cli["eval"]["returns"], rtol=1e-5, atol=1e-6)


def test_load_policy_refuses_what_it_cannot_load(tmp_path, sac_run):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        s2v.load_policy(tmp_path)
    ckpt = sac_run / "checkpoints"
    bad = tmp_path / "bad"
    bad.mkdir()
    latest = (ckpt / "latest.json").read_text()
    (bad / "latest.json").write_text(latest)
    with pytest.raises(FileNotFoundError, match="weights file"):  # not beside it
        s2v.load_policy(bad)
    # A NaN in a weight is refused, naming the tensor.
    sidecar = json.loads(latest)
    data = bytearray((ckpt / sidecar["weights"]).read_bytes())
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    start = 8 + n + header["actor.0.weight"]["data_offsets"][0]
    data[start : start + 4] = struct.pack("<f", float("nan"))
    (bad / sidecar["weights"]).write_bytes(bytes(data))
    with pytest.raises(ValueError, match="'actor.0.weight' holds NaN"):
        s2v.load_policy(bad)
    # A truncated weights file is refused naming the file, not by numpy's buffer arithmetic.
    weights = ckpt / sidecar["weights"]
    full = weights.read_bytes()
    (bad / sidecar["weights"]).write_bytes(full[: len(full) - 7])
    with pytest.raises(ValueError, match=r"checkpoint .*\.safetensors is corrupt \(truncated\?\)"):
        s2v.load_policy(bad)
    (bad / sidecar["weights"]).write_bytes(full[:12])
    with pytest.raises(ValueError, match=r"is corrupt \(truncated\?\): its header claims"):
        s2v.load_policy(bad)


def test_load_policy_dispatches_on_the_method_table(tmp_path, sac_run):
    kinds = s2v.policy.checkpoint_kinds()
    # One row per method of the Rust table, each with the kind its runs write.
    assert {row["name"] for row in kinds.values()} == {"sac", "ppo", "dagger", "aac", "drqv2"}
    assert kinds["drqv2_actor"]["role"] == "visual_rl"
    ckpt = sac_run / "checkpoints"
    latest = json.loads((ckpt / "latest.json").read_text())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / latest["weights"]).write_bytes((ckpt / latest["weights"]).read_bytes())
    # A kind outside the table is refused, naming it and the known ones.
    (bad / "latest.json").write_text(json.dumps({**latest, "kind": "dreamer_actor"}))
    with pytest.raises(ValueError, match=r"unknown kind 'dreamer_actor' \(known: sac_teacher, "):
        s2v.load_policy(bad)
    # A PPO policy is refused with what the table says it holds.
    ppo = {**latest, "kind": "ppo_teacher", "policy": {"type": "state_ppo", "params": {}}}
    (bad / "latest.json").write_text(json.dumps(ppo))
    with pytest.raises(ValueError, match="holds a state PPO teacher; load_policy rebuilds"):
        s2v.load_policy(bad)


def test_load_policy_without_torch_says_so(monkeypatch, sac_run):
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(ImportError, match="needs PyTorch"):
        s2v.load_policy(sac_run)


def test_load_runs_frames_every_run(runs_root, sac_run, dagger_run):
    frame = s2v.load_runs(runs_root)
    assert {"task", "method", "seed", "env_steps", "run_dir"} <= set(frame.columns)
    assert set(frame["method"]) == {"sac", "dagger"}
    assert set(frame["task"]) == {TASK}
    sac = frame[frame["method"] == "sac"]
    assert set(sac["seed"]) == {1} and sac["env_steps"].max() == 1200
    assert sac["eval_return"].notna().any()
    with pytest.raises(FileNotFoundError, match="no runs"):
        s2v.load_runs(runs_root / "sac" / "checkpoints")


def test_a_student_with_state_input_reads_the_rgbd_state(s2v_bin, runs_root):
    """A pick-cube student that also reads ManiSkill's rgbd-mode state (the preset's
    `student.state_input`): the torch module needs that state, reads only its first
    `state_inputs` entries, and acts as the checkpoint's head was trained to."""
    out = runs_root / "dagger-state"
    sets = [
        "run.total_env_steps=100",
        "run.threads=1",
        "run.env_threads=1",
        "run.progress=false",
        "run.checkpoint_every=100",
        "env.num_envs=2",
        "env.pixels.width=16",
        "env.pixels.height=16",
        'env.pixels.control_mode="pd_ee_delta_pose"',
        "eval.every=0",
        "eval.episodes=1",
        'student.encoder="tiny"',
        "student.head.hidden=[16]",
        "dagger.n_collect=50",
        "dagger.batch_size=16",
        "dagger.learning_starts=50",
        "dagger.buffer_size=500",
    ]
    args = ["train", "dagger", "--task", "maniskill/pick-cube-v1", "--teacher", "scripted", "--seed", "0", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    run_cli(s2v_bin, *args)
    policy = s2v.load_policy(out)
    k = policy.state_inputs
    assert 0 < k < policy.sidecar["state_dim"]
    assert policy.env_kwargs["obs_mode"] == "state+rgbd"
    rgb = torch.randint(0, 256, (3, 6, 16, 16), dtype=torch.uint8)
    depth = torch.rand(3, 2, 16, 16)
    state = torch.randn(3, policy.sidecar["state_dim"])
    with pytest.raises(ValueError, match="state"):
        policy(rgb, depth)
    base = policy(rgb, depth, state)
    privileged = state.clone()
    privileged[:, k:] += 3.0
    assert torch.equal(policy(rgb, depth, privileged), base), "reads privileged state"
    goal = state.clone()
    goal[:, k - 1] += 3.0
    assert (policy(rgb, depth, goal) - base).abs().max() > 0, "ignores its state input"
