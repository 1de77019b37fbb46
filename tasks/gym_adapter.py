"""A Gymnasium goal-env adapter: one unbatched task env for gym code (e.g. SB3's HER).

    env = GymGoalEnv("ModularFetch-4M2D-v2")
    obs, info = env.reset(seed=0, options={"module": 2})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)

It follows the GoalEnv protocol of gymnasium-robotics (`compute_reward`, `compute_terminated`,
`compute_truncated`; gymnasium 1.x itself has no GoalEnv class):
  observation    the Fetch observation, then a one-hot of the active module
  achieved_goal  the active module's outcome, state.info["outcomes"][module]
  desired_goal   the active module's goal, state.info["goals"][module] (Stack's is re-tracked)
Episodes never terminate; they truncate at the task's time limit (state.info["truncation"]).
`info` holds `is_success`, `module` and `gripper` (the grip site, which Stack's reward needs), so
`compute_reward(achieved, desired, info)` can relabel stored transitions with the env's own pure
reward; `info` may be one dict or an array/sequence of dicts (what SB3's HER buffer passes).

Stable-Baselines3's `HerReplayBuffer` passes a list of *empty* dicts unless
`copy_info_dict=True`. An adapter with a fixed `module` (every adapter of a one-module task
is one) needs nothing from them: the module is
its own, and when that module is a Stack the goals are 6-D, `achieved_goal` = [cube, grip site]
and `desired_goal` = [goal, goal], so the gripper clearance comes from the achieved goal (HER's
relabelled goals keep a 6-D shape; only their first 3 dims are the goal). An adapter that draws
its module per episode needs the module per transition: with empty infos it raises a one-line
error that says to set `copy_info_dict=True` or to fix `module`.

The jitted reset/step are shared by all adapters of one TaskConfig, so a vector of adapters
compiles once.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from curious_bench.core.goals import GOAL_SIZE

from .config import TaskConfig
from .fetch_arm import ModularFetchArm
from .registry import make, task_config


@functools.lru_cache(maxsize=8)
def _compiled(config: TaskConfig):
    env = make(config)
    return env, jax.jit(env.reset), jax.jit(env.step), jax.jit(env.compute_reward)


class GymGoalEnv(gym.Env):
    """One task env behind the Gymnasium API, with goal-env observations and `compute_reward`.

    `module` fixes the module of every episode (unless `reset(options={"module": i})` names one);
    if None, each reset draws it uniformly from the env's `np_random`, except on a one-module
    task, whose one module is then fixed (as if `module=0`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, task_id_or_config: str | TaskConfig, module: int | None = None,
                 render_mode: str | None = None, width: int = 320, height: int = 240):
        config = (task_id_or_config if isinstance(task_id_or_config, TaskConfig)
                  else task_config(task_id_or_config))
        self.task_id = task_id_or_config if isinstance(task_id_or_config, str) else None
        self.env: ModularFetchArm
        self.env, self._reset_fn, self._step_fn, self._reward_fn = _compiled(config)
        self.config = config
        self.num_modules = self.env.num_modules
        self.module_names = config.module_names
        # A one-module task has nothing to draw: its module is fixed, so SB3's empty infos work.
        if module is None and self.num_modules == 1:
            module = 0
        self.module = None if module is None else self._check_module(module)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / float(self.env.dt))}
        self._size = (width, height)
        self._renderer = None
        self._state = None

        obs_dim = self.env.observation_size + self.num_modules
        # A fixed module whose success needs clearance (Stack) carries the grip site in its
        # goals (see the module docstring).
        self._goal_carries_gripper = (self.module is not None and
                                      config.modules[self.module].spec.needs_clearance)
        size = 2 * GOAL_SIZE if self._goal_carries_gripper else GOAL_SIZE
        goal = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.observation_space = spaces.Dict({
            "observation": spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
            "achieved_goal": goal, "desired_goal": goal})
        self.action_space = spaces.Box(-1.0, 1.0, (self.env.action_size,), np.float32)
        self._one_hot = np.eye(self.num_modules, dtype=np.float32)

    # ---- Gymnasium API -------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        key = jax.random.PRNGKey(int(self.np_random.integers(2**31)))
        if options and options.get("module") is not None:
            module = self._check_module(options["module"])
            if self._goal_carries_gripper and module != self.module:
                raise ValueError(f"this adapter is fixed to {self.module_names[self.module]} "
                                 "(6-D goals that carry the grip site); build another adapter "
                                 "for another module")
        elif self.module is not None:
            module = self.module
        else:
            module = int(self.np_random.integers(self.num_modules))
        self._state = self._reset_fn(key, np.int32(module))
        obs, _, info, _ = self._unpack(self._state)
        return obs, info

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, np.float32).reshape(self.action_space.shape)
        self._state = self._step_fn(self._state, action)
        obs, reward, info, truncated = self._unpack(self._state)
        return obs, reward, False, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        if self._renderer is None:
            from .render import SceneRenderer

            self._renderer = SceneRenderer(self.env, *self._size)
        return self._renderer.render_state(self._state)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---- GoalEnv protocol ----------------------------------------------------------------------

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """The env's sparse reward (0 success, -1 otherwise), batched over the leading axes.

        `info` is one step-info dict (its `module` and `gripper` broadcast against the goals) or
        an array/sequence of them, shaped like the goals' batch axes.
        """
        achieved = np.asarray(achieved_goal, np.float32)
        desired = np.asarray(desired_goal, np.float32)
        if self._goal_carries_gripper:
            module = np.full(achieved.shape[:-1], self.module, np.int32)
            g = GOAL_SIZE
            achieved, gripper, desired = achieved[..., :g], achieved[..., g:], desired[..., :g]
        elif self.module is not None and not _has_info(info):
            module = np.full(achieved.shape[:-1], self.module, np.int32)
            gripper = np.zeros(achieved.shape, np.float32)  # only Stack reads it
        else:
            module, gripper = self._info_arrays(info)
        reward, _ = self._reward_fn(module, achieved, desired, gripper)
        return np.asarray(reward, np.float32)

    def compute_terminated(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Never: Fetch episodes only truncate (bootstrap through the time limit)."""
        return np.zeros(np.shape(achieved_goal)[:-1], bool)

    def compute_truncated(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """No goal-based truncation; the time limit is reported by `step`."""
        return np.zeros(np.shape(achieved_goal)[:-1], bool)

    # ---- internals -----------------------------------------------------------------------------

    def _check_module(self, module) -> int:
        m = int(module)
        if not 0 <= m < self.num_modules:
            raise ValueError(f"module must be in 0..{self.num_modules - 1} "
                             f"({', '.join(self.module_names)}), got {module!r}")
        return m

    def _unpack(self, state):
        info = state.info
        obs, module, outcomes, goals, gripper, reward, success, truncation = jax.device_get((
            state.obs, info["module"], info["outcomes"], info["goals"], info["gripper"],
            state.reward, state.metrics["success"], info["truncation"]))
        m = int(module)
        achieved, desired = np.array(outcomes[m], np.float32), np.array(goals[m], np.float32)
        if self._goal_carries_gripper:
            achieved = np.concatenate([achieved, np.asarray(gripper, np.float32)])
            desired = np.concatenate([desired, desired])
        observation = {
            "observation": np.concatenate([np.asarray(obs, np.float32), self._one_hot[m]]),
            "achieved_goal": achieved, "desired_goal": desired}
        step_info = {"is_success": float(success), "module": m,
                     "gripper": np.array(gripper, np.float32)}
        return observation, float(reward), step_info, bool(truncation > 0)

    @staticmethod
    def _info_arrays(info) -> tuple[np.ndarray, np.ndarray]:
        if not _has_info(info):
            raise ValueError("compute_reward got infos without 'module' (SB3's HerReplayBuffer "
                             "passes empty dicts by default): pass replay_buffer_kwargs="
                             "dict(copy_info_dict=True), or build the adapter with a fixed "
                             "module=")
        if isinstance(info, Mapping):
            return (np.asarray(info["module"], np.int32),
                    np.asarray(info["gripper"], np.float32))
        if isinstance(info, np.ndarray):
            infos = info
        else:  # a sequence of dicts (np.asarray would try to unpack the dicts)
            infos = np.empty(len(info), object)
            infos[:] = list(info)
        flat = infos.ravel()
        module = np.array([d["module"] for d in flat], np.int32).reshape(infos.shape)
        gripper = np.array([np.asarray(d["gripper"], np.float32) for d in flat],
                           np.float32).reshape(infos.shape + (GOAL_SIZE,))
        return module, gripper


def _has_info(info) -> bool:
    """Whether `info` (one dict, or an array/sequence of dicts) carries the step infos."""
    if isinstance(info, Mapping):
        return "module" in info
    first = next(iter(np.asarray(info, object).ravel()), None) if isinstance(
        info, np.ndarray) else next(iter(info), None)
    return isinstance(first, Mapping) and "module" in first
