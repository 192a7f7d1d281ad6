"""s2v from Python: s2v's native DMC / Adroit / ManiSkill envs as Gymnasium envs, its trained
checkpoints as torch policies, and its runs as pandas data frames.

    import s2v
    envs = s2v.make_vec("dmc/walker-run", 8, obs_mode="rgb", size=84)   # gymnasium VectorEnv
    obs, info = envs.reset(seed=0)                                        # uint8 [8, 3, 84, 84]
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    policy = s2v.load_policy("runs/walker-sac")                          # torch.nn.Module

Every task is also registered with Gymnasium (`gymnasium.make("s2v/dmc-walker-run-v0")`),
as are the upstream names it reproduces (`dm_control/walker-run-v0`, `AdroitHandHammer-v1`,
`PickCube-v0`); see `s2v.registration` for the mapping and `s2v.envs` for the API details.
"""

from ._native import __version__, episode_seed, mujoco_version
from .envs import OBS_MODES, S2VEnv, S2VVectorEnv, make, make_vec, tasks
from .policy import load_policy
from .registration import gym_id, register_envs, resolve_task, upstream_ids
from .runs import load_runs

register_envs()

__all__ = [
    "OBS_MODES",
    "S2VEnv",
    "S2VVectorEnv",
    "__version__",
    "episode_seed",
    "gym_id",
    "load_policy",
    "load_runs",
    "make",
    "make_vec",
    "mujoco_version",
    "resolve_task",
    "tasks",
    "upstream_ids",
]
