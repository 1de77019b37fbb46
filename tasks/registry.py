"""Versioned task ids. A leaderboard row pins a task's semantics through its id's version: change
what a task means (modules, physics, reward) and you add a new version, never edit an old one."""

from __future__ import annotations

import dataclasses
from typing import Callable

from curious_bench.core.errors import UserError
from curious_bench.core.registry import lookup

from .config import TaskConfig, achievable_task, paper_task, push_task, single_module_task
from .fetch_arm import ModularFetchArm
from .modules import Kind, Module
from .physics import BACKENDS
from .scene import PHYSICS_V1, PHYSICS_V2
from .standin import PointPushStandin, StandinConfig

# Not a benchmark task: a pure-JAX point mass with Reach/Push/Distract and the same interface,
# for smoke protocols and CI, where an MJX compile per agent would dominate.
STANDIN_ID = "PointPush-Standin-v1"
# Stand-in variants with fewer modules, for the smoke scaling study (curious_bench/scaling.py):
# 1 module (reach), 2 (reach, push0); STANDIN_ID itself has 3 (reach, push0, distract0).
STANDIN_SERIES = {
    "PointPush-Standin-1A-v1": (Module(Kind.REACH),),
    "PointPush-Standin-2A-v1": (Module(Kind.REACH), Module(Kind.PUSH, 0)),
}
STANDIN_IDS = (STANDIN_ID, *STANDIN_SERIES)


# Each version of the Fetch task ids, and the physics it pins (see scene.PhysicsSettings).
# The ids of every version exist side by side, so old records keep their meaning.
PHYSICS_VERSIONS = {1: PHYSICS_V1, 2: PHYSICS_V2}
LATEST_VERSION = max(PHYSICS_VERSIONS)


def fetch_id(stem: str, version: int = LATEST_VERSION) -> str:
    """A Fetch task id: '4M' -> 'ModularFetch-4M-v2'.

    Args:
        stem: the task's stem ("4M", "4M3D", "5A", "R2P4D", "Push0", ...).
        version: the physics version (default: the latest).

    Returns:
        The id (not checked against the registry).
    """
    return f"ModularFetch-{stem}-v{version}"


def _fetch_stems() -> dict[str, Callable[..., TaskConfig]]:
    # The appendix's task: Reach, Push, Pick&Place, Stack with 2 cubes.
    stems: dict[str, Callable[..., TaskConfig]] = {"4M": lambda **kw: paper_task(0, **kw)}
    # Series (a): the 4 achievable modules plus d distractor modules (one per distractor cube).
    for d in range(1, 13):
        stems[f"4M{d}D"] = lambda d=d, **kw: paper_task(d, **kw)
    # Series (b): 1..13 achievable modules from 1..3 cubes (see modules.achievable_series).
    for n in range(1, 14):
        stems[f"{n}A"] = lambda n=n, **kw: achievable_task(n, **kw)
    # Series (c): Reach (the module a CPU budget learns) plus d distractor modules, 1 + d modules
    # up to 16: the CPU tiers' distractor series, where module selection decides what is learned.
    for d in range(1, 16):
        stems[f"1A{d}D"] = lambda d=d, **kw: achievable_task(1, n_distractors=d, **kw)
    # Series (d): Reach and Push of p cubes, plus d distractor modules; the develop tier's task
    # is R2P4D (Reach, push0, push1 and 4 distractors: 7 modules, 2 cubes in reach).
    stems["R2P4D"] = lambda **kw: push_task(2, n_distractors=4, **kw)
    # Series (e): one cube module alone, for the learnability protocols: Push(cube 0),
    # Pick&Place(cube 0) with every goal in the air (the original's), and with half of its goals
    # on the table (T50, as gym's FetchPickAndPlace).
    stems["Push0"] = lambda **kw: single_module_task(Module(Kind.PUSH, 0), **kw)
    stems["PickPlace0"] = lambda **kw: single_module_task(Module(Kind.PICK_PLACE, 0), **kw)
    stems["PickPlace0T50"] = lambda **kw: single_module_task(Module(Kind.PICK_PLACE, 0),
                                                             table_goal_p=0.5, **kw)
    # Series (f): Push of cube 0 alone, in R2P4D's scene: with its second cube in reach, or with
    # its four distractor cubes in the observation (no module for either): what in R2P4D, beside
    # its other modules, stops Push.
    stems["Push0With2Cubes"] = lambda **kw: single_module_task(Module(Kind.PUSH, 0), n_cubes=2,
                                                               **kw)
    stems["Push0With4DCubes"] = lambda **kw: single_module_task(Module(Kind.PUSH, 0),
                                                                n_distractors=4, **kw)
    return stems


def _build_registry() -> dict[str, Callable[[], TaskConfig | StandinConfig]]:
    tasks: dict[str, Callable[[], TaskConfig | StandinConfig]] = {}
    for version in sorted(PHYSICS_VERSIONS, reverse=True):  # latest first in listings
        physics = PHYSICS_VERSIONS[version]
        for stem, build in _fetch_stems().items():
            tasks[fetch_id(stem, version)] = lambda b=build, p=physics: b(physics=p)
    tasks[STANDIN_ID] = StandinConfig
    for task_id, modules in STANDIN_SERIES.items():
        tasks[task_id] = lambda modules=modules: StandinConfig(modules=modules)
    return tasks


TASKS = _build_registry()


def list_tasks() -> list[str]:
    """Lists the registered task ids.

    Returns:
        The Fetch ids at each physics version, latest first, then the stand-ins.
    """
    # Latest version first: 4M, 4M1D..4M12D, 1A..13A, 1A1D..1A15D, R2P4D, Push0, PickPlace0,
    # PickPlace0T50, Push0With2Cubes, Push0With4DCubes; then -v1; stand-ins.
    return list(TASKS)


def task_config(task_id: str, backend: str | None = None) -> TaskConfig | StandinConfig:
    """The config a registered task id names.

    Args:
        task_id: a registered id (`list_tasks()`).
        backend: the physics engine (`tasks.physics.BACKENDS`); None: the id's own, MJX for the
            Fetch ids.

    Returns:
        The task's `TaskConfig`, or `StandinConfig` for a stand-in.

    Raises:
        UserError: an unknown id (the message lists the known ones), or a backend `with_backend`
            refuses.
    """
    return with_backend(lookup("task", task_id, TASKS)(), backend)


def with_backend(config: TaskConfig | StandinConfig, backend: str | None):
    """A task config on another physics engine.

    Args:
        config: the task.
        backend: the physics engine (`tasks.physics.BACKENDS`); None: unchanged.

    Returns:
        (TaskConfig | StandinConfig): `config` with `backend` (itself when already on it).

    Raises:
        UserError: an unknown backend, or one given for a task without MuJoCo physics (the
            stand-in).
    """
    if backend is None or backend == getattr(config, "backend", None):
        return config
    if backend not in BACKENDS:
        raise UserError(f"unknown physics backend {backend!r}; known: {', '.join(BACKENDS)}")
    if isinstance(config, StandinConfig):
        raise UserError(f"the pure-JAX stand-in has no MuJoCo physics: backend {backend!r} "
                        "applies to the ModularFetch tasks only")
    return dataclasses.replace(config, backend=backend)


def make(task_id: str | TaskConfig | StandinConfig,
         backend: str | None = None) -> ModularFetchArm | PointPushStandin:
    """Builds a task's env.

    Args:
        task_id: a registered id (`list_tasks()`), or an explicit `TaskConfig` /
            `StandinConfig`.
        backend: the physics engine (`tasks.physics.BACKENDS`); None: the config's own.

    Returns:
        The env: `ModularFetchArm`, or `PointPushStandin` for a stand-in.

    Raises:
        UserError: an unknown id or backend (see `task_config`).
    """
    config = (with_backend(task_id, backend) if isinstance(task_id, (TaskConfig, StandinConfig))
              else task_config(task_id, backend))
    if isinstance(config, StandinConfig):
        return PointPushStandin(config)
    return ModularFetchArm(config)
