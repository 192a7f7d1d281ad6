"""Alignment fixtures for s2v's Adroit tasks, recorded from Gymnasium-Robotics.

Run in a throwaway virtualenv (never needed by the build or at run time):

    python3 -m venv /tmp/venv-adroit
    /tmp/venv-adroit/bin/pip install gymnasium-robotics==1.2.3 gymnasium==0.29.1 \
        numpy==1.26.4 mujoco==3.17.0
    MUJOCO_GL=egl /tmp/venv-adroit/bin/python tools/adroit/make_fixtures.py \
        crates/envs/fixtures/adroit

gymnasium-robotics 1.2.3 (the paper's version) does not load under MuJoCo 3.17: its
`adroit_assets.xml` sets `<option apirate=...>`, an attribute MuJoCo removed (it only paced
the old remote API and never affected simulation). This script loads a copy of the assets
with that one attribute removed, which is exactly the asset change upstream shipped in
1.4.x; nothing else is touched. gymnasium 0.29.1 is the MujocoEnv of 1.2.3's time.
Cross-check (2026-12-12): gymnasium-robotics 1.4.2 with gymnasium 1.4.0 and numpy 2.4.6,
whose assets load unmodified, produces byte-identical .bin and .png files.

For each task and seed it records one whole episode (200 steps) driven by actions from a
SplitMix64 stream (reproduced by the Rust test, so actions need no storage), drawn in
[-1.2, 1.2] so that the reference's clipping is exercised:

* `<task>_seed<k>.json`: versions, the reset state (qpos, qvel), the model fields reset_model
  randomised (named as in the reference's `set_env_state`), success flags, truncation;
* `<task>_seed<k>.bin`: little-endian float32 observations ((steps+1) x obs_dim, the reset
  observation first), then float64 rewards: dense v1 (the reference's), dense v2 (upstream's
  sign fix, Gymnasium-Robotics PR #220: the 0.1*|palm - x| term becomes -0.1*|palm - x|),
  and sparse (recorded from the reference's `Sparse` env run in lockstep);
* `<task>_fixed.png`: the seed-0 reset state rendered 128x128 from camera `fixed`;
* `<task>_primed.*` (hammer, relocate, door): 60 steps from a seed-0 state set through the
  reference's `initial_state_dict` at or near success (nail driven in, ball at the target,
  door open), since random actions alone never succeed there.
"""

import json
import os
import shutil
import sys
import tempfile

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.mujoco import mujoco_env

import gymnasium_robotics

TASKS = {
    # task: (gym id stem, obs dim, action dim)
    "hammer": ("AdroitHandHammer", 46, 26),
    "pen": ("AdroitHandPen", 45, 24),
    "relocate": ("AdroitHandRelocate", 39, 30),
    "door": ("AdroitHandDoor", 39, 28),
}
SEEDS = [0, 1]
STEPS = 200
# Primed episodes only need to show success switching on and off.
PRIMED_STEPS = 60
ACTION_LIMIT = 1.2
MASK64 = (1 << 64) - 1
ASSETS_NOTE = ""


def splitmix64(state):
    state = (state + 0x9E3779B97F4A7C15) & MASK64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return state, z ^ (z >> 31)


def action_stream(seed, dim):
    """Uniform numbers in [-ACTION_LIMIT, ACTION_LIMIT]: 53 random bits per entry."""
    state = (seed * 1_000_003 + 12345) & MASK64
    while True:
        a = np.empty(dim)
        for i in range(dim):
            state, z = splitmix64(state)
            u = (z >> 11) * (1.0 / (1 << 53))
            a[i] = (2.0 * u - 1.0) * ACTION_LIMIT
        yield a


def patch_assets():
    """Loads Adroit models from a copy of the assets without the removed `apirate`."""
    src = os.path.join(os.path.dirname(gymnasium_robotics.__file__), "envs", "assets", "adroit_hand")
    dst = os.path.join(tempfile.mkdtemp(prefix="adroit-assets-"), "adroit_hand")
    shutil.copytree(src, dst)
    path = os.path.join(dst, "adroit_assets.xml")
    with open(path) as f:
        text = f.read()
    patched = text.replace(' apirate="200"', "")
    if patched == text:
        return False  # 1.4.x ships the assets without it
    with open(path, "w") as f:
        f.write(patched)
    original = mujoco_env.MujocoEnv._initialize_simulation

    def initialize(self):
        real = os.path.realpath(self.fullpath)
        if real.startswith(os.path.realpath(src) + os.sep):
            self.fullpath = os.path.join(dst, os.path.relpath(real, os.path.realpath(src)))
        return original(self)

    mujoco_env.MujocoEnv._initialize_simulation = initialize
    return True


def palm_distance(task, u):
    """|palm - x| of the v1 reward's sign-bugged term (None for pen, which has none)."""
    names = u._model_names
    palm = u.data.site_xpos[names.site_name2id["S_grasp"]]
    if task == "hammer" or task == "relocate":
        other = u.data.xpos[names.body_name2id["Object"]]
    elif task == "door":
        other = u.data.site_xpos[names.site_name2id["S_handle"]]
    else:
        return None
    return float(np.linalg.norm(palm - other))


def task_state(task, u):
    names = u._model_names
    m = u.model
    if task == "hammer":
        return {"board_pos": m.body_pos[names.body_name2id["nail_board"]].tolist()}
    if task == "pen":
        return {"desired_orien": m.body_quat[names.body_name2id["target"]].tolist()}
    if task == "relocate":
        return {
            "obj_pos": m.body_pos[names.body_name2id["Object"]].tolist(),
            "target_pos": m.site_pos[names.site_name2id["target"]].tolist(),
        }
    return {"door_body_pos": m.body_pos[names.body_name2id["frame"]].tolist()}


def primed_state(task, u):
    """A reset state at or near success, through the reference's own `initial_state_dict`."""
    names = u._model_names
    state = {k: np.asarray(v, dtype=np.float64) for k, v in task_state(task, u).items()}
    qpos = u.data.qpos.copy()
    if task == "hammer":
        # Nail driven almost fully in: its head 6 mm from the goal.
        qpos[u.model.jnt_qposadr[names.joint_name2id["nail_dir"]]] = 0.085
    elif task == "relocate":
        # Ball released at the target: success until it falls away.
        offset = state["target_pos"] - state["obj_pos"]
        for axis, name in enumerate(["OBJTx", "OBJTy", "OBJTz"]):
            qpos[u.model.jnt_qposadr[names.joint_name2id[name]]] = offset[axis]
    elif task == "door":
        # Door swung open past the success angle.
        qpos[u.model.jnt_qposadr[names.joint_name2id["door_hinge"]]] = 1.4
    else:
        return None
    state["qpos"] = qpos
    state["qvel"] = u.data.qvel.copy()
    return state


def record(task, seed, out_dir, primed=False):
    stem, obs_dim, act_dim = TASKS[task]
    render = seed == SEEDS[0] and not primed
    kwargs = dict(render_mode="rgb_array", width=128, height=128, camera_name="fixed") if render else {}
    env = gym.make(f"{stem}-v1", **kwargs)
    sparse_env = gym.make(f"{stem}Sparse-v1")
    obs, _ = env.reset(seed=seed)
    sparse_obs, _ = sparse_env.reset(seed=seed)
    steps = STEPS
    name = f"{task}_seed{seed}"
    if primed:
        options = {"initial_state_dict": primed_state(task, env.unwrapped)}
        if options["initial_state_dict"] is None:
            return
        obs, _ = env.reset(seed=seed, options=options)
        sparse_obs, _ = sparse_env.reset(seed=seed, options=options)
        steps = PRIMED_STEPS
        name = f"{task}_primed"
    assert np.array_equal(obs, sparse_obs), "dense and sparse envs start apart"
    u = env.unwrapped
    assert obs.shape == (obs_dim,) and u.model.nu == act_dim
    if render:
        import imageio.v3 as iio

        frame = env.render()
        assert frame.shape == (128, 128, 3)
        iio.imwrite(os.path.join(out_dir, f"{task}_fixed.png"), frame)
    meta = {
        "reference": (
            f"gymnasium-robotics {gymnasium_robotics.__version__}{ASSETS_NOTE}, "
            f"gymnasium {gym.__version__}, mujoco {mujoco.__version__}, numpy {np.__version__}"
        ),
        "gym_id": f"{stem}-v1",
        "task": task,
        "seed": seed,
        "steps": steps,
        "primed": primed,
        "obs_dim": obs_dim,
        "action_dim": act_dim,
        "action_limit": ACTION_LIMIT,
        "frame_skip": u.frame_skip,
        "timestep": u.model.opt.timestep,
        "init_qpos": u.data.qpos.tolist(),
        "init_qvel": u.data.qvel.tolist(),
        "init_time": u.data.time,
        "task_state": task_state(task, u),
    }
    observations = [obs.astype(np.float32)]
    dense_v1, dense_v2, sparse, success = [], [], [], []
    truncated_at = None
    actions = action_stream(seed, act_dim)
    for t in range(steps):
        a = next(actions)
        obs, reward, terminated, truncated, info = env.step(a)
        s_obs, s_reward, _, s_truncated, s_info = sparse_env.step(a)
        assert np.array_equal(obs, s_obs) and s_info["success"] == info["success"]
        assert not terminated
        dist = palm_distance(task, u)
        observations.append(obs.astype(np.float32))
        dense_v1.append(float(reward))
        dense_v2.append(float(reward) if dist is None else float(reward) - 0.2 * dist)
        sparse.append(float(s_reward))
        success.append("1" if info["success"] else "0")
        if truncated and truncated_at is None:
            truncated_at = t + 1
    meta["success"] = "".join(success)
    meta["truncated_at"] = truncated_at
    meta["bin"] = f"{name}.bin"
    meta["bin_layout"] = "f32 obs[(steps+1)*obs_dim], f64 dense_v1[steps], f64 dense_v2[steps], f64 sparse[steps]"
    with open(os.path.join(out_dir, meta["bin"]), "wb") as f:
        f.write(np.stack(observations).astype("<f4").tobytes())
        for rewards in (dense_v1, dense_v2, sparse):
            f.write(np.asarray(rewards, dtype="<f8").tobytes())
    with open(os.path.join(out_dir, f"{name}.json"), "w") as f:
        json.dump(meta, f, indent=1)
    print(name, "successes", meta["success"].count("1"), "sum v1", sum(dense_v1))
    env.close()
    sparse_env.close()


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else "crates/envs/fixtures/adroit"
    os.makedirs(out_dir, exist_ok=True)
    global ASSETS_NOTE
    ASSETS_NOTE = " (apirate removed)" if patch_assets() else ""
    for task in TASKS:
        for seed in SEEDS:
            record(task, seed, out_dir)
        record(task, SEEDS[0], out_dir, primed=True)


if __name__ == "__main__":
    main()
