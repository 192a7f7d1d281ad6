#!/usr/bin/env python3
"""Generates the DMC alignment fixtures (crates/envs/fixtures/dmc/) from dm_control itself.

Run in a throwaway virtualenv, never in CI:
    python3 -m venv /tmp/venv-dmc
    /tmp/venv-dmc/bin/pip install dm-control==1.0.50 mujoco==3.17.0
    MUJOCO_GL=egl /tmp/venv-dmc/bin/python tools/dmc/make_fixtures.py

One file per task, `<domain>-<task>.bin.gz` = gzip of
    u32 little-endian header length, UTF-8 JSON header, then float64 little-endian arrays
    laid out as the header's `arrays` list says (name, offset in values, shape).
Everything is float64 (the initial state must be bit-exact, rewards need 1e-8); size is kept
down by checking observations only every `obs_every` steps (the whole episode is still
replayed, so any divergence shows up) and by generating the actions instead of storing them:
splitmix64(action_seed) -> u = (x >> 11) * 2^-53 -> a = 2u - 1, row by row, the same stream
the Rust test rebuilds. Frames of camera 0 (84x84 RGB, PNG) are written for seed 0 at
`FRAME_STEPS` as `frames/<domain>-<task>_s<seed>_t<step>.png`.
"""
import gzip
import json
import os
import struct
import sys
import zlib

import mujoco
import numpy as np
from dm_control import suite

import importlib.metadata

TASKS = [
    ("acrobot", "swingup"), ("ball_in_cup", "catch"), ("cartpole", "balance"),
    ("cartpole", "swingup"), ("cheetah", "run"), ("finger", "spin"), ("hopper", "hop"),
    ("hopper", "stand"), ("humanoid", "walk"), ("pendulum", "swingup"), ("point_mass", "easy"),
    ("reacher", "easy"), ("reacher", "hard"), ("swimmer", "swimmer6"), ("walker", "run"),
    ("walker", "stand"), ("walker", "walk"),
]
SEEDS = [0, 1]
OBS_EVERY = 50
FRAME_STEPS = [0, 100]
MASK = (1 << 64) - 1


def action_seed(seed):
    return 0x5EED_0000 + seed


def splitmix_actions(seed, steps, dim):
    state = seed & MASK
    out = np.empty((steps, dim))
    for i in range(steps):
        for j in range(dim):
            state = (state + 0x9E3779B97F4A7C15) & MASK
            z = state
            z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
            z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
            z ^= z >> 31
            out[i, j] = 2.0 * ((z >> 11) * 2.0 ** -53) - 1.0
    return out


def task_state(domain, physics):
    """The randomness beyond qpos/qvel, in the JSON shape s2v's `task_state()` uses."""
    model = physics.named.model
    if domain in ("reacher", "swimmer"):
        return {"target": [float(model.geom_pos["target", "x"]), float(model.geom_pos["target", "y"])]}
    if domain == "cheetah":
        return {"qacc_warmstart": [float(x) for x in physics.data.qacc_warmstart]}
    return None


def flat(obs):
    return np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in obs.values()])


def write_png(path, rgb):
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def record(domain, task, seed, frames_dir):
    env = suite.load(domain, task, task_kwargs={"random": seed})
    physics = env.physics
    ts = env.reset()
    init = {
        "qpos": physics.data.qpos.copy(), "qvel": physics.data.qvel.copy(),
        "act": physics.data.act.copy(), "qacc_warmstart": physics.data.qacc_warmstart.copy(),
        "time": np.array([physics.data.time]),
    }
    initial_task_state = task_state(domain, physics)
    steps = int(round(env._step_limit))
    nu = env.action_spec().shape[0]
    actions = splitmix_actions(action_seed(seed), steps, nu)
    obs_rows, obs_steps = [flat(ts.observation)], [0]
    rewards, step_types, discounts = [], [int(ts.step_type)], []
    frames = []
    for t in range(steps + 1):
        if seed == SEEDS[0] and t in FRAME_STEPS:
            name = f"{domain}-{task}_s{seed}_t{t}.png"
            write_png(os.path.join(frames_dir, name), physics.render(84, 84, camera_id=0))
            frames.append({"step": t, "file": f"frames/{name}"})
        if t == steps:
            break
        ts = env.step(actions[t])
        rewards.append(float(ts.reward))
        step_types.append(int(ts.step_type))
        discounts.append(float(ts.discount))
        if (t + 1) % OBS_EVERY == 0 or t + 1 == steps:
            obs_rows.append(flat(ts.observation))
            obs_steps.append(t + 1)
    arrays = dict(init)
    arrays["rewards"] = np.array(rewards)
    arrays["step_types"] = np.array(step_types, dtype=np.float64)
    arrays["discounts"] = np.array(discounts)
    arrays["obs"] = np.stack(obs_rows)
    arrays["first_action"] = actions[0]
    meta = {
        "seed": seed, "action_seed": action_seed(seed), "steps": steps, "obs_steps": obs_steps,
        "task_state": initial_task_state, "frames": frames,
    }
    return meta, arrays


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(__file__), "..", "..", "crates", "envs", "fixtures", "dmc")
    frames_dir = os.path.join(out_dir, "frames")
    os.makedirs(frames_dir, exist_ok=True)
    only = set(sys.argv[2:])
    for domain, task in TASKS:
        name = f"{domain}-{task}"
        if only and name not in only:
            continue
        header = {"task": f"dmc/{name}", "dm_control": importlib.metadata.version("dm-control"),
                  "mujoco": mujoco.__version__, "episodes": [], "arrays": []}
        payload, offset = [], 0
        for seed in SEEDS:
            meta, arrays = record(domain, task, seed, frames_dir)
            header["episodes"].append(meta)
            for key, value in arrays.items():
                value = np.ascontiguousarray(value, dtype="<f8")
                header["arrays"].append({"name": f"{seed}/{key}", "offset": offset, "shape": list(value.shape)})
                payload.append(value.tobytes())
                offset += value.size
        head = json.dumps(header).encode()
        blob = struct.pack("<I", len(head)) + head + b"".join(payload)
        with gzip.open(os.path.join(out_dir, f"{name}.bin.gz"), "wb", compresslevel=9) as f:
            f.write(blob)
        print(name, "ok", flush=True)


if __name__ == "__main__":
    main()
