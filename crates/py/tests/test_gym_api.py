"""Gymnasium compliance of the s2v envs: check_env for one task per suite in state and pixel
modes, spaces that match the observations, registration and the upstream names."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import s2v

ONE_PER_SUITE = ["dmc/cartpole-swingup", "adroit/hammer-v1", "maniskill/pick-cube-v1"]


@pytest.mark.parametrize("task", ONE_PER_SUITE)
@pytest.mark.parametrize("obs_mode", ["state", "rgb", "state+rgbd"])
def test_check_env_passes(task, obs_mode):
    kwargs = {} if obs_mode == "state" else {"size": 32}
    env = s2v.make(task, obs_mode=obs_mode, seed=0, **kwargs)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    if obs_mode != "state":
        rgb = obs["rgb"] if isinstance(obs, dict) else obs
        assert rgb.dtype == np.uint8 and rgb.shape[1:] == (32, 32)
        # A rendered image, not a blank buffer.
        assert rgb.std() > 1.0
    if obs_mode == "state+rgbd":
        depth = obs["depth"]
        assert depth.dtype == np.float32 and np.all(np.isfinite(depth)) and depth.max() > 0
    env.close()


def test_vector_env_spaces_match_observations():
    envs = s2v.make_vec("dmc/walker-run", 3, obs_mode="state+rgb", size=24, frame_stack=2, seed=0, threads=2)
    obs, _ = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    assert obs["rgb"].shape == (3, 6, 24, 24) and obs["state"].shape == (3, 24)
    assert obs["state"].dtype == np.float32
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert envs.observation_space.contains(obs)
    assert reward.shape == (3,) and terminated.dtype == np.bool_ and truncated.dtype == np.bool_
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    envs.close()


def test_registered_with_gymnasium_and_upstream_names():
    env = gym.make("s2v/dmc-cartpole-swingup-v0", obs_mode="state")
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    env.close()
    envs = gym.make_vec("s2v/adroit-door-v1", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, envs.single_observation_space.shape[0])
    envs.close()
    assert s2v.resolve_task("dm_control/walker-run-v0") == "dmc/walker-run"
    assert s2v.resolve_task("AdroitHandHammer-v1") == "adroit/hammer-v1"
    assert s2v.resolve_task("PickCube-v0") == "maniskill/pick-cube-v0"
    assert s2v.resolve_task("OpenCabinetDrawer-v1") == "maniskill/open-cabinet-drawer-v0"
    assert gym.spec("dm_control/walker-run-v0").kwargs["task"] == "dmc/walker-run"
    env = gym.make("AdroitHandHammer-v1")
    assert env.unwrapped.task == "adroit/hammer-v1"
    env.close()
    # Every upstream name and Gymnasium id maps to a registered task.
    ids = {t["id"] for t in s2v.tasks()}
    assert set(s2v.upstream_ids().values()) <= ids
    assert len(ids) >= 40


def test_tasks_lists_specs():
    tasks = {t["id"]: t for t in s2v.tasks()}
    walker = tasks["dmc/walker-run"]
    assert walker["spec"]["state_dim"] == 24 and walker["spec"]["action_dim"] == 6
    assert walker["gym_id"] == "s2v/dmc-walker-run-v0"
    assert "dm_control/walker-run-v0" in walker["upstream_ids"]


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="did you mean 'dmc/walker-run'"):
        s2v.make("dmc/walker-rnu")
    with pytest.raises(ValueError, match="obs_mode"):
        s2v.make("dmc/walker-run", obs_mode="pixels")
    with pytest.raises(ValueError, match="frame_stack"):
        s2v.make("dmc/walker-run", frame_stack=3)
    # The presets come from the renderer's own list (no second copy in Python).
    with pytest.raises(ValueError, match="fast-aa-noshadow"):
        s2v.make("dmc/walker-run", obs_mode="rgb", preset="blurry")
    shadowless = s2v.make("dmc/cartpole-swingup", obs_mode="rgb", size=48, preset="fast-aa-noshadow")
    assert shadowless.reset(seed=0)[0].shape == (3, 48, 48)
    env = s2v.make("dmc/walker-run", seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6))
    env.reset()
    with pytest.raises(ValueError, match="expected 6 numbers"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="entry 2 is NaN"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0]))
    envs = s2v.make_vec("dmc/walker-run", 2, seed=0)
    envs.reset()
    with pytest.raises(ValueError):
        envs.step(np.zeros((3, 6)))


def test_vector_step_names_the_shape_given_and_expected():
    envs = s2v.make_vec("dmc/walker-run", 2, seed=0)
    envs.reset()
    # (3, 6) has as many numbers as (2, 9); it used to be reported as the latter.
    with pytest.raises(ValueError, match=r"actions of shape \(3, 6\), expected \(2, 6\)"):
        envs.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match=r"actions of shape \(12,\), expected \(2, 6\)"):
        envs.step(np.zeros(12))
    envs.step(np.zeros((2, 6)))


def test_an_env_used_from_another_thread_raises_runtime_error():
    import threading

    env = s2v.make("dmc/walker-run", seed=0)
    env.reset(seed=0)
    envs = s2v.make_vec("dmc/walker-run", 2, seed=0)
    envs.reset()
    caught: list[BaseException] = []

    def use_elsewhere():
        for call in (lambda: env.step(np.zeros(6)), lambda: envs.step(np.zeros((2, 6)))):
            try:
                call()
            except BaseException as e:  # noqa: BLE001 - the point is which kind arrives
                caught.append(e)

    t = threading.Thread(target=use_elsewhere, name="worker")
    t.start()
    t.join()
    assert len(caught) == 2
    for e in caught:
        assert isinstance(e, RuntimeError), repr(e)
        assert "thread that created it" in str(e) and "'worker'" in str(e)
    # The owner thread still steps both.
    env.step(np.zeros(6))
    envs.step(np.zeros((2, 6)))


def test_use_after_close_and_bad_seeds_name_what_is_wrong():
    env = s2v.make("dmc/walker-run", seed=0)
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match=r"step\(\) after close\(\)"):
        env.step(np.zeros(6))
    with pytest.raises(RuntimeError, match=r"reset\(\) after close\(\)"):
        env.reset()
    envs = s2v.make_vec("dmc/walker-run", 2, seed=0)
    envs.close()
    with pytest.raises(RuntimeError, match=r"step\(\) after close\(\)"):
        envs.step(np.zeros((2, 6)))
    env = s2v.make("dmc/walker-run", seed=0)
    for bad in (2**64, -1):
        with pytest.raises(ValueError, match=r"seed must be in \[0, 2\*\*64 - 1\], got"):
            env.reset(seed=bad)
    env.reset(seed=2**64 - 1)
    with pytest.raises(ValueError, match=r"seed must be in \[0, 2\*\*64 - 1\]"):
        s2v.make_vec("dmc/walker-run", 2, seed=2**64)
    envs = s2v.make_vec("dmc/walker-run", 2, seed=0)
    with pytest.raises(ValueError, match=r"seed must be in \[0, 2\*\*64 - 1\]"):
        envs.reset(seed=2**64)


def test_mujoco_warnings_are_python_warnings_not_stderr(capfd):
    """cheetah's model file uses MuJoCo's deprecated `settotalmass`: the package raises that as
    an `s2v.MuJoCoWarning` (filterable like any warning) instead of printing to stderr."""
    capfd.readouterr()
    for build in (lambda: s2v.make("dmc/cheetah-run"), lambda: s2v.make_vec("dmc/cheetah-run", 2)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            env = build()
            env.reset(seed=0)
            env.close()
        _, err = capfd.readouterr()
        assert "MuJoCo warning" not in err, err
        texts = [str(w.message) for w in caught if issubclass(w.category, s2v.MuJoCoWarning)]
        assert any("settotalmass" in t for t in texts), [str(w.message) for w in caught]
    # Ignored like any other warning category.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", category=s2v.MuJoCoWarning)
        s2v.make("dmc/cheetah-run").close()
    assert not [w for w in caught if issubclass(w.category, s2v.MuJoCoWarning)]
