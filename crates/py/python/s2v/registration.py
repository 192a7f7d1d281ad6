"""Task names: s2v ids, their Gymnasium ids and the upstream names s2v accepts.

Why a table here: the upstream suites name their tasks differently (dm_control via shimmy,
Gymnasium-Robotics, ManiSkill2 0.5.3), and each upstream name must map to the s2v task *and
reward version* that reproduces it, which is a decision, not a string rule:
  dm_control/<domain>-<task>-v0  -> dmc/<domain>-<task>
  AdroitHand<Task>-v1            -> adroit/<task>-v1 (Gymnasium-Robotics 1.2.3's dense reward)
  <ManiSkill2 id>                -> maniskill/<task>-v0 (ManiSkill2 0.5.3's own dense reward;
                                    its MS1 tasks OpenCabinetDrawer and MoveBucket are -v1 there)
Gymnasium ids: `s2v/` + the s2v id with `/` as `-`, plus `-v0` where the id has no version:
`dmc/walker-run` -> `s2v/dmc-walker-run-v0`, `adroit/hammer-v1` -> `s2v/adroit-hammer-v1`.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache

from . import _native

_MANISKILL2_IDS = {
    "pick-cube": "PickCube-v0",
    "stack-cube": "StackCube-v0",
    "peg-insertion-side": "PegInsertionSide-v0",
    "pick-single": "PickSingleYCB-v0",
    "pick-clutter": "PickClutterYCB-v0",
    "turn-faucet": "TurnFaucet-v0",
    "open-cabinet-drawer": "OpenCabinetDrawer-v1",
    "move-bucket": "MoveBucket-v1",
}


@lru_cache(maxsize=None)
def _registry() -> tuple[tuple[str, tuple[str, ...]], ...]:
    return tuple((e["id"], tuple(e["aliases"])) for e in json.loads(_native.registry_json()))


def gym_id(task: str) -> str:
    """The Gymnasium id of an s2v id."""
    name = task.replace("/", "-")
    return "s2v/" + (name if re.search(r"-v\d+$", name) else name + "-v0")


@lru_cache(maxsize=None)
def upstream_ids() -> dict[str, str]:
    """Upstream name -> s2v id, for every upstream task s2v reproduces."""
    ids = {task for task, _ in _registry()}
    out: dict[str, str] = {}
    for task in sorted(ids):
        suite, name = task.split("/", 1)
        if suite == "dmc":
            out[f"dm_control/{name}-v0"] = task
        elif suite == "adroit" and name.endswith("-v1"):
            out[f"AdroitHand{name[:-3].capitalize()}-v1"] = task
        elif suite == "maniskill" and name.endswith("-v0"):
            upstream = _MANISKILL2_IDS.get(name[:-3])
            if upstream is None:
                raise RuntimeError(f"no ManiSkill2 name is recorded for s2v task {task}")
            out[upstream] = task
    return out


@lru_cache(maxsize=None)
def _gym_ids() -> dict[str, str]:
    return {gym_id(task): task for task, _ in _registry()}


def resolve_task(name: str) -> str:
    """The canonical s2v id of an s2v id or alias, a Gymnasium id or an upstream name; an
    unknown name is a ValueError with the nearest known id."""
    if name in _gym_ids():
        return _gym_ids()[name]
    if name in upstream_ids():
        return upstream_ids()[name]
    return _native.canonical_id(name)


def register_envs() -> None:
    """Registers every task with Gymnasium under its `s2v/...` id, and the upstream names not
    already registered by their own package (shimmy, gymnasium_robotics keep theirs)."""
    import gymnasium

    names = dict(_gym_ids())
    names.update(upstream_ids())
    for name, task in names.items():
        if name in gymnasium.registry:
            continue
        gymnasium.register(
            id=name,
            entry_point="s2v.envs:S2VEnv",
            vector_entry_point="s2v.envs:S2VVectorEnv",
            kwargs={"task": task},
            disable_env_checker=False,
        )
