"""Gymnasium environments over s2v's native envs: one env (`make`) and a vector env (`make_vec`).

Why a Python layer at all: the native module (`s2v._native`) only steps envs and hands back
numpy arrays that own the Rust buffers; everything Gymnasium defines (spaces, info dicts,
seeding, autoreset mode) lives here, in plain Python, so it follows Gymnasium's rules exactly.

Observations (`obs_mode`):
  "state"       float32 [D]
  "rgb"         uint8 [C, H, W] (channel-major, as the s2v networks read them; C = 3 x cameras
                x frame_stack, oldest frame first)
  "rgbd"        dict(rgb=uint8 [C, H, W], depth=float32 [cameras x frame_stack, H, W] metres)
  "state+rgb"   dict(state=..., rgb=...)
  "state+rgbd"  dict(state=..., rgb=..., depth=...)
Vector envs add a leading [num_envs] axis to every array.

Seeding (the same rule as s2v's VecEnv, `s2v rollout` and `s2v eval`): with base seed S, env i
runs its episode e from `episode_seed(S, i, e)`. `reset(seed=S)` sets the base and restarts
at episode 0; `reset()` after an episode ended starts the next episode; `reset()` in the
middle of an episode restarts that same episode.

Autoreset (vector env): Gymnasium's `AutoresetMode.SAME_STEP`. A step that ends an episode
returns the first observation of the next episode; the ended episode's last observation is
in `info["final_obs"]` (an object array, None for the other envs, mask `info["_final_obs"]`),
its return and length in `info["episode"] = {"r", "l"}` (mask `info["_episode"]`).
`terminated` (a terminal state: do not bootstrap) and `truncated` (the time limit) are kept
apart. Tasks that define success report it in `info["success"]` (mask `info["_success"]`).
"""

from __future__ import annotations

import json
import os
import threading
import warnings
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .registration import resolve_task

OBS_MODES = ("state", "rgb", "rgbd", "state+rgb", "state+rgbd")
PRESETS = tuple(_native.visual_presets())

_SPECS: dict[str, dict] = {}


class MuJoCoWarning(UserWarning):
    """A warning MuJoCo gave while compiling or stepping a model (for example a deprecated
    attribute in a task's model file). Silence with
    `warnings.filterwarnings("ignore", category=s2v.MuJoCoWarning)`."""


def _raise_mujoco_warnings(stacklevel: int = 3) -> None:
    """MuJoCo's queued warnings as Python warnings, attributed `stacklevel` frames up (the
    default: the caller of the method that calls this)."""
    for text in _native.take_mujoco_warnings():
        warnings.warn(text, MuJoCoWarning, stacklevel=stacklevel)


def _base_spec(task: str) -> dict:
    """The task's spec without wrappers (built once per task, state only)."""
    if task not in _SPECS:
        probe = _native.NativeEnv(task, json.dumps({"pixels": None}))
        _raise_mujoco_warnings(stacklevel=4)
        _SPECS[task] = json.loads(probe.spec_json())
    return _SPECS[task]


def _random_seed() -> int:
    return int.from_bytes(os.urandom(8), "little") >> 1


_SEED_MAX = 2**64 - 1


def _check_seed(seed: Any, what: str = "seed") -> int:
    """A seed as the native side takes it: one int in [0, 2**64 - 1], or a ValueError naming it."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{what} must be an int in [0, 2**64 - 1], got {seed!r}")
    if not 0 <= int(seed) <= _SEED_MAX:
        raise ValueError(f"{what} must be in [0, 2**64 - 1], got {int(seed)}")
    return int(seed)


class _OwnerThread:
    """The thread an env was made on. The native env (its MuJoCo data and, with pixels, the EGL
    context that is current on that thread only) cannot move to another thread, so every call
    from another thread is refused with a RuntimeError (not the native layer's panic, a
    BaseException that `except Exception` would not catch)."""

    def __init__(self, task: str):
        self.task = task
        self.ident = threading.get_ident()
        self.name = threading.current_thread().name

    def check(self, what: str) -> None:
        if threading.get_ident() != self.ident:
            raise RuntimeError(
                f"task {self.task}: {what}() called from thread "
                f"{threading.current_thread().name!r}, but this env was made on thread "
                f"{self.name!r}; an s2v env must be used on the thread that created it (its "
                "MuJoCo renderer's EGL context is bound to that thread). Make one env per thread."
            )


class _Layout:
    """What one task + options looks like from Python: native options, spaces, composition."""

    def __init__(
        self,
        task: str,
        obs_mode: str,
        size: int | Sequence[int] | None,
        cameras: Sequence[str] | None,
        frame_stack: int,
        action_repeat: int,
        preset: str,
    ):
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode {obs_mode!r} is not one of {', '.join(OBS_MODES)}")
        if preset not in PRESETS:
            raise ValueError(f"preset {preset!r} is not one of {', '.join(PRESETS)}")
        for name, value in (("frame_stack", frame_stack), ("action_repeat", action_repeat)):
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        self.task = resolve_task(task)
        self.obs_mode = obs_mode
        base = _base_spec(self.task)
        self.pixels = obs_mode != "state"
        self.depth = obs_mode.endswith("rgbd")
        pixels = None
        if self.pixels:
            img = base["default_image"]
            if size is None:
                height, width = img["height"], img["width"]
            elif isinstance(size, (int, np.integer)):
                height = width = int(size)
            else:
                height, width = (int(s) for s in size)
            cams = list(cameras) if cameras else list(img["cameras"])
            self.num_cameras = max(len(cams), 1)
            self.height, self.width = height, width
            pixels = {
                "width": width,
                "height": height,
                "cameras": cams,
                "depth": self.depth,
                "preset": preset,
            }
        elif frame_stack > 1:
            raise ValueError(f"task {self.task}: frame_stack needs an image obs_mode, not 'state'")
        elif cameras or size is not None:
            raise ValueError(f"task {self.task}: size/cameras need an image obs_mode, not 'state'")
        self.frame_stack = int(frame_stack)
        self.options_json = json.dumps(
            {"pixels": pixels, "action_repeat": int(action_repeat), "frame_stack": self.frame_stack}
        )

    def finish(self, spec: dict) -> None:
        """Spaces from the wrapped env's spec."""
        self.spec = spec
        state = spaces.Box(-np.inf, np.inf, (spec["state_dim"],), np.float32)
        parts: dict[str, spaces.Space] = {}
        if self.obs_mode.startswith("state"):
            parts["state"] = state
        if self.pixels:
            c = 3 * self.num_cameras * self.frame_stack
            parts["rgb"] = spaces.Box(0, 255, (c, self.height, self.width), np.uint8)
        if self.depth:
            c = self.num_cameras * self.frame_stack
            parts["depth"] = spaces.Box(0.0, np.inf, (c, self.height, self.width), np.float32)
        if len(parts) == 1:
            self.observation_space = next(iter(parts.values()))
        else:
            self.observation_space = spaces.Dict(parts)
        self.action_space = spaces.Box(
            np.asarray(spec["action_low"], np.float32),
            np.asarray(spec["action_high"], np.float32),
            dtype=np.float32,
        )

    def compose(self, state, rgb, depth):
        """The observation of one mode from the native arrays (no copy)."""
        mode = self.obs_mode
        if mode == "state":
            return state
        if mode == "rgb":
            return rgb
        out = {}
        if mode.startswith("state"):
            out["state"] = state
        out["rgb"] = rgb
        if self.depth:
            out["depth"] = depth
        return out


class S2VEnv(gym.Env):
    """One s2v task as a `gymnasium.Env`. See the module doc for observations and seeding.

    `env_index` picks whose seeds to follow: env `i` of a vector env with the same base seed
    (0 = the seeds of `s2v rollout`).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str,
        *,
        obs_mode: str = "state",
        size: int | Sequence[int] | None = None,
        cameras: Sequence[str] | None = None,
        frame_stack: int = 1,
        action_repeat: int = 1,
        preset: str = "fast",
        seed: int | None = None,
        env_index: int = 0,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError(
                f"render_mode {render_mode!r}: s2v envs render as observations; use obs_mode='rgb'"
            )
        self._layout = _Layout(task, obs_mode, size, cameras, frame_stack, action_repeat, preset)
        self._owner = _OwnerThread(self._layout.task)
        self._native = _native.NativeEnv(self._layout.task, self._layout.options_json)
        _raise_mujoco_warnings(stacklevel=4)
        self._layout.finish(json.loads(self._native.spec_json()))
        self.observation_space = self._layout.observation_space
        self.action_space = self._layout.action_space
        self.spec_s2v = self._layout.spec
        self.task = self._layout.task
        self._base_seed = _random_seed() if seed is None else _check_seed(seed)
        if isinstance(env_index, bool) or not isinstance(env_index, (int, np.integer)) or env_index < 0:
            raise ValueError(f"env_index must be an int >= 0, got {env_index!r}")
        self._env_index = int(env_index)
        self._episode = 0
        self._ended = False
        self._running = False

    def _live(self, what: str):
        """The native env, after checking the env is open and on its own thread."""
        if self._native is None:
            raise RuntimeError(f"task {self.task}: {what}() after close(); make a new env")
        self._owner.check(what)
        return self._native

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        native = self._live("reset")
        if seed is not None:
            seed = _check_seed(seed)
        super().reset(seed=seed)
        if options:
            raise ValueError(f"task {self.task}: reset options are not supported, got {options!r}")
        if seed is not None:
            self._base_seed, self._episode = seed, 0
        elif self._ended:
            self._episode += 1
        episode_seed = _native.episode_seed(self._base_seed, self._env_index, self._episode)
        state, rgb, depth = native.reset(episode_seed)
        _raise_mujoco_warnings()
        self._ended, self._running = False, True
        info = {"episode_seed": episode_seed}
        return self._layout.compose(state, rgb, depth), info

    def step(self, action):
        native = self._live("step")
        if not self._running:
            raise RuntimeError(
                f"task {self.task}: step() after the episode ended (or before reset()); call reset()"
            )
        action = np.ascontiguousarray(action, dtype=np.float64).reshape(-1)
        (state, rgb, depth), reward, terminated, truncated, success = native.step(action)
        _raise_mujoco_warnings()
        info = {}
        if success >= 0:
            info["success"] = bool(success)
        if terminated or truncated:
            self._ended, self._running = True, False
        return self._layout.compose(state, rgb, depth), reward, terminated, truncated, info

    def physics_state(self) -> dict:
        """time, qpos, qvel, act after the last reset/step (what `s2v rollout` traces)."""
        return json.loads(self._live("physics_state").physics_state_json())

    def task_state(self) -> Any:
        """What the task randomised at reset."""
        return json.loads(self._live("task_state").task_state_json())

    def close(self):
        self._native = None


class S2VVectorEnv(VectorEnv):
    """`num_envs` envs of one task stepped on s2v's native thread pool (`threads` threads, the
    caller's among them) with the GIL released. See the module doc for autoreset and info."""

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        task: str,
        num_envs: int,
        *,
        obs_mode: str = "state",
        size: int | Sequence[int] | None = None,
        cameras: Sequence[str] | None = None,
        frame_stack: int = 1,
        action_repeat: int = 1,
        preset: str = "fast",
        seed: int | None = None,
        threads: int | None = None,
    ):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self._layout = _Layout(task, obs_mode, size, cameras, frame_stack, action_repeat, preset)
        self.num_envs = int(num_envs)
        self.task = self._layout.task
        if threads is None:
            threads = min(self.num_envs, os.cpu_count() or 1)
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads!r}")
        self._threads = int(threads)
        self._base_seed = _random_seed() if seed is None else _check_seed(seed)
        self._owner = _OwnerThread(self.task)
        self._closed = False
        self._native = self._build()
        _raise_mujoco_warnings(stacklevel=4)
        self._fresh = True
        self._layout.finish(json.loads(self._native.spec_json()))
        self.spec_s2v = self._layout.spec
        self.single_observation_space = self._layout.observation_space
        self.single_action_space = self._layout.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._reports_success = bool(self.spec_s2v["reports_success"])
        self._needs_reset = True

    def _build(self):
        return _native.NativeVecEnv(
            self._layout.task, self._layout.options_json, self.num_envs, self._threads, self._base_seed
        )

    def _live(self, what: str):
        """The native vector env, after checking it is open and on its own thread."""
        if self._closed or self._native is None:
            raise RuntimeError(f"task {self.task}: {what}() after close(); make a new vector env")
        self._owner.check(what)
        return self._native

    @property
    def threads(self) -> int:
        return self._live("threads").threads()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._live("reset")
        if options:
            raise ValueError(f"task {self.task}: reset options are not supported, got {options!r}")
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
                raise ValueError(
                    f"seed must be one int (env i then runs episode e from episode_seed(seed, i, e)), got {seed!r}"
                )
            seed = _check_seed(seed)
            if seed != self._base_seed or not self._fresh:
                self._base_seed = seed
                self._native = None  # its threads stop before the new set starts
                self._native = self._build()
        self._fresh = False
        state, rgb, depth = self._native.reset()
        _raise_mujoco_warnings()
        self._needs_reset = False
        return self._layout.compose(state, rgb, depth), {}

    def step(self, actions):
        native = self._live("step")
        if self._needs_reset:
            raise RuntimeError(f"task {self.task}: step() before reset()")
        given = np.shape(actions)
        expected = self.action_space.shape
        if given != expected:
            raise ValueError(f"task {self.task}: actions of shape {given}, expected {expected}")
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        obs, rewards, terminated, truncated, success, finals, episodes = native.step(actions)
        _raise_mujoco_warnings()
        n = self.num_envs
        info: dict[str, Any] = {}
        if self._reports_success:
            info["success"], info["_success"] = success == 1, np.ones(n, bool)
        if finals:
            final_obs = np.full(n, None, dtype=object)
            mask = np.zeros(n, bool)
            for i, state, rgb, depth in finals:
                final_obs[i], mask[i] = self._layout.compose(state, rgb, depth), True
            info["final_obs"], info["_final_obs"] = final_obs, mask
            r, length, ep_mask = np.zeros(n), np.zeros(n, np.int64), np.zeros(n, bool)
            for i, ret, steps, _success, _any in episodes:
                r[i], length[i], ep_mask[i] = ret, steps, True
            info["episode"] = {"r": r, "l": length}
            info["_episode"] = ep_mask
        return self._layout.compose(*obs), rewards, terminated, truncated, info

    def close_extras(self, **kwargs):
        self._native = None
        self._closed = True


def make(task: str, **kwargs) -> S2VEnv:
    """One env: `s2v.make("dmc/walker-run", obs_mode="state+rgb", size=84, seed=0)`.
    `task` is an s2v id, alias, Gymnasium id (`s2v/dmc-walker-run-v0`) or upstream name
    (`dm_control/walker-run-v0`, `AdroitHandHammer-v1`, `PickCube-v0`)."""
    return S2VEnv(task, **kwargs)


def make_vec(task: str, num_envs: int, **kwargs) -> S2VVectorEnv:
    """A vector env: `s2v.make_vec("dmc/walker-run", 8, obs_mode="rgb", size=84, threads=2)`."""
    return S2VVectorEnv(task, num_envs, **kwargs)


def tasks() -> list[dict]:
    """Every task: `{"id", "aliases", "gym_id", "upstream_ids", "spec"}` (builds each once)."""
    from .registration import gym_id, upstream_ids

    ups: dict[str, list[str]] = {}
    for name, task in upstream_ids().items():
        ups.setdefault(task, []).append(name)
    out = []
    for entry in json.loads(_native.tasks_json()):
        _SPECS.setdefault(entry["id"], entry["spec"])
        entry["gym_id"] = gym_id(entry["id"])
        entry["upstream_ids"] = ups.get(entry["id"], [])
        out.append(entry)
    return out
