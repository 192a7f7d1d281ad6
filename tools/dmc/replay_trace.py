#!/usr/bin/env python3
"""Replays an `s2v rollout` trace of a DMC task in dm_control and prints the deviations.

    s2v rollout --task dmc/walker-run --steps 2000 --out /tmp/walker
    MUJOCO_GL=egl /tmp/venv-dmc/bin/python tools/dmc/replay_trace.py /tmp/walker/trace.jsonl

Each `reset` line's physics state (qpos, qvel, act, time) and `task` object (target position,
cheetah's warm start) are loaded into dm_control inside `physics.reset_context()`, as the
task's own `initialize_episode` would have left them; every `step` line's action is then fed
to `env.step` and dm_control's flattened observation, reward, step type and qpos/qvel are
compared with the trace. Exits non-zero if observations differ by more than 1e-6 or rewards
by more than 1e-8 (the alignment tests' tolerances). Needs dm-control==1.0.50, mujoco==3.17.0.
"""
import argparse
import json
import sys

import numpy as np
from dm_control import suite

OBS_TOLERANCE = 1e-6
REWARD_TOLERANCE = 1e-8


def flat(obs):
    return np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in obs.values()])


def load_state(env, physics_state, task_state):
    physics = env.physics
    with physics.reset_context():
        physics.data.qpos[:] = physics_state["qpos"]
        physics.data.qvel[:] = physics_state["qvel"]
        physics.data.act[:] = physics_state["act"]
        physics.data.time = physics_state["time"]
        task_state = task_state or {}
        if "target" in task_state:
            x, y = task_state["target"]
            physics.named.model.geom_pos["target", ["x", "y"]] = x, y
            if "target_light" in physics.named.model.light_pos.axes.row.names:
                physics.named.model.light_pos["target_light", ["x", "y"]] = x, y
    if "qacc_warmstart" in task_state:
        physics.data.qacc_warmstart[:] = task_state["qacc_warmstart"]
    return flat(env.task.get_observation(physics))


def to_ctrl(env, action):
    low, high = env.physics.model.actuator_ctrlrange.T
    limited = env.physics.model.actuator_ctrllimited.astype(bool)
    a = np.asarray(action, dtype=np.float64)
    scaled = low + (a + 1.0) * 0.5 * (high - low)
    return np.where(limited & ((low != -1.0) | (high != 1.0)), scaled, a)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trace", help="DIR/trace.jsonl written by `s2v rollout`")
    args = parser.parse_args()
    with open(args.trace) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    header = lines[0]
    if header.get("type") != "header" or not header["task"].startswith("dmc/"):
        sys.exit(f"{args.trace}: not a DMC rollout trace (header {header.get('task')!r})")
    domain, task = header["task"][len("dmc/"):].split("-", 1)
    env = suite.load(domain, task)
    worst = {"obs": 0.0, "reward": 0.0, "qpos": 0.0, "qvel": 0.0}
    step_type_mismatches, steps, episodes = 0, 0, 0
    for line in lines[1:]:
        if line["type"] == "reset":
            env.reset()
            obs = load_state(env, line["physics"], line["task"])
            worst["obs"] = max(worst["obs"], float(np.max(np.abs(obs - line["state"]))))
            episodes += 1
            continue
        ts = env.step(to_ctrl(env, line["action"]))
        steps += 1
        physics = env.physics
        worst["obs"] = max(worst["obs"], float(np.max(np.abs(flat(ts.observation) - line["state"]))))
        worst["reward"] = max(worst["reward"], abs(float(ts.reward) - line["reward"]))
        worst["qpos"] = max(worst["qpos"], float(np.max(np.abs(physics.data.qpos - line["physics"]["qpos"]))))
        worst["qvel"] = max(worst["qvel"], float(np.max(np.abs(physics.data.qvel - line["physics"]["qvel"]))))
        if ts.last() != (line["terminated"] or line["truncated"]):
            step_type_mismatches += 1
    print(f"{header['task']}: {episodes} episodes, {steps} steps replayed in dm_control")
    print("max |obs diff| {obs:.3e}  max |reward diff| {reward:.3e}  "
          "max |qpos diff| {qpos:.3e}  max |qvel diff| {qvel:.3e}".format(**worst))
    print(f"step type mismatches: {step_type_mismatches}")
    ok = worst["obs"] <= OBS_TOLERANCE and worst["reward"] <= REWARD_TOLERANCE and not step_type_mismatches
    print("OK" if ok else "MISMATCH")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
