"""Steps/s of `s2v.make_vec` against dm_control's own loop, Gymnasium's SyncVectorEnv over
dm_control, EnvPool's DMC envs (when `envpool` imports) and the Rust VecEnv alone.

Why this file: issue 20 asks whether the Python package keeps the native envs' speed. Run it
through tools/bench_python.sh (which makes the bench venv with dm-control==1.0.50). The machine
is shared and noisy, so every repetition runs all variants of a case back to back (interleaved
A/B), the median of the repetitions is reported, and the figures that matter are ratios:
  s2v / dm_control loop  (per env step, the same random actions)
  Python overhead        1 - make_vec steps/s / Rust VecEnv steps/s (same envs, same threads)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import s2v  # noqa: E402
from s2v import _native  # noqa: E402

SIZE = 84


def random_actions(num_envs: int, dim: int, k: int = 64, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(k, num_envs, dim))


def s2v_make_vec(task, num_envs, threads, pixels, steps, preset="fast"):
    kwargs = dict(obs_mode="rgb", size=SIZE, preset=preset) if pixels else {}
    envs = s2v.make_vec(task, num_envs, seed=0, threads=threads, **kwargs)
    acts = random_actions(num_envs, envs.single_action_space.shape[0])
    envs.reset(seed=0)
    start = time.perf_counter()
    for t in range(steps):
        envs.step(acts[t % len(acts)])
    elapsed = time.perf_counter() - start
    envs.close()
    return num_envs * steps / elapsed


def rust_vec_env(task, num_envs, threads, pixels, steps):
    probe = s2v.make(task)
    dim = probe.action_space.shape[0]
    pix = {"width": SIZE, "height": SIZE, "cameras": [], "depth": False, "preset": "fast"} if pixels else None
    options = json.dumps({"pixels": pix, "action_repeat": 1, "frame_stack": 1})
    acts = np.ascontiguousarray(random_actions(num_envs, dim).reshape(-1, dim))
    seconds = _native.bench_rust_vec_env(s2v.resolve_task(task), options, num_envs, threads, 0, steps, acts)
    return num_envs * steps / seconds


def _dmc_names(task):
    domain, name = s2v.resolve_task(task).split("/", 1)[1].split("-", 1)
    return domain, name


def dm_control_loop(task, _num_envs, _threads, pixels, steps):
    """dm_control's own loop: one env, `env.step`, `physics.render` for pixels."""
    from dm_control import suite

    env = suite.load(*_dmc_names(task), task_kwargs={"random": 0})
    acts = random_actions(1, env.action_spec().shape[0])[:, 0]
    env.reset()
    if pixels:  # the first render makes the GL context: not part of stepping
        env.physics.render(SIZE, SIZE, camera_id=0)
    start = time.perf_counter()
    for t in range(steps):
        ts = env.step(acts[t % len(acts)])
        if pixels:
            env.physics.render(SIZE, SIZE, camera_id=0)
        if ts.last():
            env.reset()
    return steps / (time.perf_counter() - start)


class DmcGym(gym.Env):
    """The thinnest Gymnasium env over a dm_control task (what shimmy does, minus options)."""

    def __init__(self, task, pixels, seed):
        from dm_control import suite

        self.env = suite.load(*_dmc_names(task), task_kwargs={"random": seed})
        self.pixels = pixels
        spec = self.env.action_spec()
        self.action_space = gym.spaces.Box(spec.minimum.astype(np.float32), spec.maximum.astype(np.float32))
        if pixels:
            self.observation_space = gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)
        else:
            dim = sum(int(np.prod(v.shape)) for v in self.env.observation_spec().values())
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float64)

    def _obs(self, ts):
        if self.pixels:
            return self.env.physics.render(SIZE, SIZE, camera_id=0)
        return np.concatenate([np.asarray(v, np.float64).ravel() for v in ts.observation.values()])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs(self.env.reset()), {}

    def step(self, action):
        ts = self.env.step(action)
        return self._obs(ts), float(ts.reward or 0.0), False, ts.last(), {}


def sync_vector_dm_control(task, num_envs, _threads, pixels, steps):
    envs = gym.vector.SyncVectorEnv([lambda i=i: DmcGym(task, pixels, i) for i in range(num_envs)])
    acts = random_actions(num_envs, envs.single_action_space.shape[0])
    envs.reset(seed=0)
    start = time.perf_counter()
    for t in range(steps):
        envs.step(acts[t % len(acts)])
    elapsed = time.perf_counter() - start
    envs.close()
    return num_envs * steps / elapsed


def envpool_dmc(task, num_envs, threads, _pixels, steps):
    import envpool

    domain, name = _dmc_names(task)
    camel = "".join(p.capitalize() for p in f"{domain}_{name}".replace("-", "_").split("_"))
    envs = envpool.make_dm(f"{camel}-v1", num_envs=num_envs, num_threads=threads, seed=0)
    acts = random_actions(num_envs, envs.action_spec().shape[0])
    envs.reset()
    start = time.perf_counter()
    for t in range(steps):
        envs.step(acts[t % len(acts)])
    return num_envs * steps / (time.perf_counter() - start)


def envpool_available() -> str | None:
    try:
        import envpool  # noqa: F401
    except Exception as e:  # any import failure: report why, bench the rest
        return f"{type(e).__name__}: {e}"
    return None


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tasks", nargs="+", default=["dmc/walker-run", "dmc/cartpole-swingup"])
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--state-steps", type=int, default=1500, help="batched steps per state measurement")
    p.add_argument("--pixel-steps", type=int, default=25, help="batched steps per pixel measurement")
    args = p.parse_args()
    n = args.num_envs
    envpool_error = envpool_available()
    print(f"# s2v {s2v.__version__}, MuJoCo {s2v.mujoco_version()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; load: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(f"# envpool: {'available' if envpool_error is None else 'not used (' + envpool_error + ')'}")
    results = []
    for task in args.tasks:
        for pixels in (False, True):
            steps = args.pixel_steps if pixels else args.state_steps
            variants = [
                ("s2v make_vec, 1 thread", n, 1, s2v_make_vec),
                ("Rust VecEnv, 1 thread", n, 1, rust_vec_env),
                ("s2v make_vec, 2 threads", n, 2, s2v_make_vec),
                ("Rust VecEnv, 2 threads", n, 2, rust_vec_env),
                ("dm_control loop (1 env)", 1, 1, dm_control_loop),
                ("SyncVectorEnv over dm_control", n, 1, sync_vector_dm_control),
            ]
            if envpool_error is None and not pixels:
                variants += [("EnvPool, 1 thread", n, 1, envpool_dmc), ("EnvPool, 2 threads", n, 2, envpool_dmc)]
            if pixels:  # dm_control renders with the model's own settings: s2v's `reference`
                variants.append(
                    ("s2v make_vec, 1 thread, reference preset", n, 1,
                     lambda *a: s2v_make_vec(*a, preset="reference"))
                )
            samples = {name: [] for name, *_ in variants}
            for _rep in range(args.reps + 1):  # the first round warms up and is dropped
                for name, num_envs, threads, fn in variants:
                    # The same env steps for every variant: a single env runs n times longer.
                    total = steps * n if num_envs == 1 else steps
                    sps = fn(task, num_envs, threads, pixels, total)
                    if _rep:
                        samples[name].append(sps)
            med = {k: statistics.median(v) for k, v in samples.items()}
            dmc = med["dm_control loop (1 env)"]
            obs = f"{SIZE}x{SIZE} rgb" if pixels else "state"
            print(f"\n## {task}, {obs}, {n} envs (median of {args.reps}; range in brackets)")
            print("| variant | env steps/s | vs dm_control loop |")
            print("|---|---:|---:|")
            for name in samples:
                lo, hi = min(samples[name]), max(samples[name])
                print(f"| {name} | {med[name]:,.0f} [{lo:,.0f}–{hi:,.0f}] | {med[name] / dmc:.2f}x |")
            for t in (1, 2):
                py, rust = med[f"s2v make_vec, {t} thread{'s' if t > 1 else ''}"], med[f"Rust VecEnv, {t} thread{'s' if t > 1 else ''}"]
                print(f"Python overhead over the Rust VecEnv, {t} thread(s): {100 * (1 - py / rust):+.1f}%")
            results.append({"task": task, "obs": obs, "median_steps_per_s": med})
    print("\n" + json.dumps(results))


if __name__ == "__main__":
    main()
