"""The Modular Goal Fetch Arm task family (SPEC section 1)."""

import contextlib as _contextlib
import io as _io

with _contextlib.redirect_stdout(_io.StringIO()):  # mjx prints a notice about optional warp
    import mujoco.mjx  # noqa: F401

from .config import TaskConfig, achievable_task, paper_task
from .fetch_arm import ModularFetchArm
from .modules import Kind, Module
from .registry import LATEST_VERSION, TASKS, fetch_id, list_tasks, make, task_config

__all__ = ["LATEST_VERSION", "TASKS", "fetch_id", "Kind", "Module", "ModularFetchArm",
           "TaskConfig", "achievable_task", "list_tasks", "make", "paper_task", "task_config"]
