"""Versioned task ids. A leaderboard row pins a task's semantics through its id's version: change
what a task means (modules, physics, reward) and you add a new version, never edit an old one."""

from __future__ import annotations

from typing import Callable

from .config import TaskConfig, achievable_task, paper_task
from .fetch_arm import ModularFetchArm


def _build_registry() -> dict[str, Callable[[], TaskConfig]]:
    tasks: dict[str, Callable[[], TaskConfig]] = {
        # The appendix's task: Reach, Push, Pick&Place, Stack with 2 cubes.
        "ModularFetch-4M-v1": lambda: paper_task(0),
    }
    # Series (a): the 4 achievable modules plus d distractor modules (one per distractor cube).
    for d in range(1, 13):
        tasks[f"ModularFetch-4M{d}D-v1"] = lambda d=d: paper_task(d)
    # Series (b): 1..13 achievable modules from 1..3 cubes (see modules.achievable_series).
    for n in range(1, 14):
        tasks[f"ModularFetch-{n}A-v1"] = lambda n=n: achievable_task(n)
    return tasks


TASKS = _build_registry()


def list_tasks() -> list[str]:
    return list(TASKS)  # registration order: 4M, 4M1D..4M12D, 1A..13A


def task_config(task_id: str) -> TaskConfig:
    try:
        return TASKS[task_id]()
    except KeyError:
        raise KeyError(f"unknown task {task_id!r}; registered tasks: "
                       f"{', '.join(list_tasks())}") from None


def make(task_id: str | TaskConfig) -> ModularFetchArm:
    """An env from a registered id, or from an explicit TaskConfig."""
    config = task_id if isinstance(task_id, TaskConfig) else task_config(task_id)
    return ModularFetchArm(config)
