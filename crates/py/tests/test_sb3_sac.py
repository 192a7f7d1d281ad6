"""A real learner on an s2v env: Stable-Baselines3's SAC on dmc/cartpole-swingup (state, action
repeat 4) for 6000 agent steps (about 1.5 minutes on 2 cores) must lift the deterministic
return well above the untrained policy's. Measured when written: untrained 22, zero actions
0.03, trained 195 (seed 0); the bar (100, and 75 above untrained) is out of reach of a
pipeline that scrambles observations, rewards or actions, and leaves room for CPU rounding."""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import SAC

import s2v

TASK, REPEAT = "dmc/cartpole-swingup", 4


def _deterministic_return(model, episodes: int = 3) -> float:
    env = s2v.make(TASK, seed=1000, action_repeat=REPEAT)
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=1000) if ep == 0 else env.reset()
        done, total = False, 0.0
        while not done:
            action = model.predict(obs, deterministic=True)[0]
            obs, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def test_sb3_sac_improves_its_return():
    torch.set_num_threads(1)
    env = s2v.make(TASK, seed=0, action_repeat=REPEAT)
    model = SAC(
        "MlpPolicy",
        env,
        seed=0,
        learning_starts=500,
        batch_size=128,
        policy_kwargs=dict(net_arch=[64, 64]),
        device="cpu",
        verbose=0,
    )
    before = _deterministic_return(model)
    model.learn(6000)
    after = _deterministic_return(model)
    print(f"SB3 SAC on {TASK}: deterministic return {before:.1f} untrained -> {after:.1f} after 6000 steps")
    assert after > 100.0 and after > before + 75.0, (before, after)
