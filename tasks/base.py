"""The env base the task envs share: the public face of a modular goal env on brax's `Env` /
`State` interface (`contract.ModularGoalEnv` is the protocol it satisfies).

A subclass gives its physics (`reset`, `step`, `sensor_offset`) and its config (with
`modules`, `episode_length`, `observation_size`); the base owns the module arrays, the sizes,
the reset prologue (the random streams of an episode and the module choice), the reward and
success of a state, and the goal accessors, so the Fetch env and the stand-in cannot drift
apart. `done` is always 0: episodes only truncate at the time limit.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from . import contract
from . import modules as mod

ACTION_SIZE = 4  # gripper target displacement (x, y, z) and finger opening


class EpisodeKeys(NamedTuple):
    """The random streams of one episode, split from its reset key in this order."""

    cubes: jax.Array
    distractors: jax.Array
    goals: jax.Array
    walk: jax.Array


class ModularEnv(Env):
    """The shared face: `config.modules` over `n_cubes` cubes in reach."""

    renderable = False  # a MuJoCo scene that `tasks.render` can draw
    backend_name = "jax"

    def __init__(self, config: Any, n_cubes: int):
        self.config = config
        self.modules = mod.module_arrays(config.modules, n_cubes)

    @property
    def num_modules(self) -> int:
        return self.modules.num_modules

    @property
    def action_size(self) -> int:
        return ACTION_SIZE

    @property
    def observation_size(self) -> int:
        return self.config.observation_size

    @property
    def backend(self) -> str:
        return self.backend_name

    def episode_start(self, rng: jax.Array, module: jax.Array | None):
        """(the episode's random streams, its module): `module` is the agent's choice, drawn
        uniformly when None."""
        cubes, dis, goals, module_rng, walk = jax.random.split(rng, 5)
        if module is None:
            module = jax.random.randint(module_rng, (), 0, self.num_modules)
        return EpisodeKeys(cubes, dis, goals, walk), module

    def make_state(self, pipeline_state: Any, obs: jax.Array, info: dict) -> State:
        """The brax `State` of `info`'s goals and outcomes: sparse reward, success, no `done`."""
        reward, success = contract.info_reward(self.modules, info)
        return State(pipeline_state, obs, reward, jnp.zeros(()),
                     {"success": success.astype(jnp.float32)}, info)

    def active_goal(self, state: State) -> jax.Array:
        return state.info["goals"][state.info["module"]]

    def compute_reward(self, module, achieved, goal, gripper):
        """Batched sparse reward and success (see `modules.compute_reward`)."""
        return mod.compute_reward(self.modules, module, achieved, goal, gripper)
