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

from pathlib import Path as _Path


def _preload_native_libraries() -> None:
    """The relocatable wheel's native library does not name libtorch and libmujoco as its own
    dependencies (so the wheel bundles neither and auditwheel finds nothing external); they are
    loaded here, RTLD_GLOBAL, from the installed `torch` and `mujoco` packages, which the wheel
    pins. `s2v/_preload.json` lists them; a wheel built for a checkout has none and links them
    itself."""
    import ctypes
    import importlib.util
    import json

    listing = _Path(__file__).parent / "_preload.json"
    if not listing.is_file():
        return
    for package, relative in json.loads(listing.read_text()):
        spec = importlib.util.find_spec(package)
        locations = list(spec.submodule_search_locations or []) if spec else []
        if not locations:
            raise ImportError(
                f"s2v needs the `{package}` package (its wheel pins the version: "
                f"`pip install s2v` installs it); `{package}` is not importable here"
            )
        path = _Path(locations[0]) / relative
        if not path.is_file():
            raise ImportError(
                f"s2v needs {path} from the `{package}` package, which is missing: reinstall the "
                f"pinned version (`pip show s2v` lists it under Requires)"
            )
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


_preload_native_libraries()

from . import _native  # noqa: E402
from ._native import __version__, episode_seed, mujoco_version  # noqa: E402

# The wheel ships the model files it needs as package data (s2v/_assets, see its
# LICENSES.md); the native envs read them there instead of in a checkout's .deps.
# S2V_ASSETS_DIR / S2V_DEPS_DIR still win. A wheel built for a checkout has none.
if (_Path(__file__).parent / "_assets").is_dir():
    _native.set_packaged_asset_dir(str(_Path(__file__).parent / "_assets"))

from .envs import OBS_MODES, MuJoCoWarning, S2VEnv, S2VVectorEnv, make, make_vec, tasks
from .policy import load_policy
from .registration import gym_id, register_envs, resolve_task, upstream_ids
from .runs import load_runs

register_envs()

__all__ = [
    "MuJoCoWarning",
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
