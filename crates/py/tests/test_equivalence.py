"""The Python envs are the native envs: a Python rollout equals `s2v rollout`'s trace for the
same seed and actions, and the vector env equals N single envs step for step across
auto-resets (whatever its thread count)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import s2v
from conftest import run_cli


@pytest.mark.parametrize("task,steps", [("dmc/cartpole-swingup", 1100), ("adroit/door-v1", 450)])
def test_python_rollout_equals_cli_trace(s2v_bin, tmp_path, task, steps):
    out = tmp_path / "rollout"
    run_cli(s2v_bin, "rollout", "--task", task, "--seed", "3", "--steps", str(steps), "--out", str(out))
    records = [json.loads(line) for line in (out / "trace.jsonl").read_text().splitlines()]
    assert records[0]["type"] == "header" and records[0]["task"] == task
    env = s2v.make(task, seed=3)
    resets = steps_seen = 0
    obs = None
    for rec in records[1:]:
        if rec["type"] == "reset":
            obs, info = env.reset()
            assert info["episode_seed"] == rec["episode_seed"]
            resets += 1
        else:
            obs, reward, terminated, truncated, info = env.step(np.array(rec["action"]))
            assert reward == rec["reward"], f"step {rec['step']}"
            assert (terminated, truncated) == (rec["terminated"], rec["truncated"])
            assert info.get("success") == rec["success"]
            steps_seen += 1
        np.testing.assert_array_equal(obs, np.asarray(rec["state"], np.float32), err_msg=f"{rec['type']} {rec['step']}")
        physics = env.physics_state()
        for key in ("qpos", "qvel", "time"):
            assert physics[key] == rec["physics"][key], f"{key} at {rec['type']} {rec['step']}"
    assert steps_seen == steps and resets >= 2  # the trace crossed an episode boundary


def _single_envs(task, n, seed, **kwargs):
    return [s2v.make(task, seed=seed, env_index=i, **kwargs) for i in range(n)]


@pytest.mark.parametrize("threads", [1, 2])
def test_vector_env_equals_single_envs_across_autoresets(threads):
    task, n, seed = "dmc/cartpole-swingup", 3, 7
    kwargs = dict(obs_mode="state+rgb", size=16, action_repeat=8)
    envs = s2v.make_vec(task, n, seed=seed, threads=threads, **kwargs)
    singles = _single_envs(task, n, seed, **kwargs)
    obs, _ = envs.reset(seed=seed)
    single_obs = [e.reset(seed=seed)[0] for e in singles]
    rng = np.random.default_rng(0)
    episode_len = envs.spec_s2v["episode_len"]
    assert episode_len == 125
    returns = np.zeros(n)
    ends = 0
    for t in range(2 * episode_len + 10):
        for i in range(n):
            for k in ("state", "rgb"):
                np.testing.assert_array_equal(obs[k][i], single_obs[i][k], err_msg=f"step {t} env {i} {k}")
        actions = rng.uniform(-1, 1, size=(n, 1))
        obs, rewards, terminated, truncated, info = envs.step(actions)
        for i, env in enumerate(singles):
            o, r, term, trunc, _ = env.step(actions[i])
            assert rewards[i] == r and terminated[i] == term and truncated[i] == trunc
            returns[i] += r
            if term or trunc:
                ends += 1
                assert info["_final_obs"][i]
                final = info["final_obs"][i]
                np.testing.assert_array_equal(final["state"], o["state"])
                np.testing.assert_array_equal(final["rgb"], o["rgb"])
                assert info["_episode"][i] and info["episode"]["r"][i] == pytest.approx(returns[i], abs=1e-9)
                assert info["episode"]["l"][i] == episode_len
                returns[i] = 0.0
                o, _ = env.reset()
            elif "_final_obs" in info:
                assert not info["_final_obs"][i]
            single_obs[i] = o
    assert ends == 2 * n


def test_vector_reset_with_seed_restarts_the_same_episodes():
    envs = s2v.make_vec("dmc/walker-run", 2, seed=5, threads=2)
    first, _ = envs.reset(seed=5)
    envs.step(np.zeros((2, 6)))
    again, _ = envs.reset(seed=5)
    np.testing.assert_array_equal(first, again)
    other, _ = envs.reset(seed=6)
    assert not np.array_equal(first, other)
    # Env 1 follows episode_seed(5, 1, 0), as env_index=1 of a single env does.
    single = s2v.make("dmc/walker-run", seed=5, env_index=1)
    np.testing.assert_array_equal(envs.reset(seed=5)[0][1], single.reset()[0])
