"""A cheap pure-JAX stand-in for the Modular Goal Fetch Arm, with the same interface.

Learner tests compile and run against this in seconds instead of the MJX env's 30+ s compiles.
The scene is a point "gripper" that moves by MAX_DISPLACEMENT * action[:3] per step inside a box,
one cube on the table that follows the point's xy motion while the point is within PUSH_RADIUS
of it (a sticky push: the cube stays on the table, so lifting the point lets go), and one
out-of-reach distractor that random-walks. Modules, goal spaces and rewards come from
`curious_bench.tasks.modules`, so reward semantics match the real env; the entity table has the
same layout (row 0 gripper, then cubes, then distractors).

It is a `base.ModularEnv`, as `ModularFetchArm` is: brax's `State` (its `pipeline_state` the
entity table), the same `info`, built and advanced by the same `contract` functions, and `done`
always 0 (time-limit truncation only).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from curious_bench.core.identity import named
from curious_bench.tasks import base, contract, distractors, scene
from curious_bench.tasks import modules as mod

MAX_DISPLACEMENT = 0.05  # as the real env: one step moves at most 5 cm per axis
PUSH_RADIUS = 0.03  # the cube follows the point's xy motion while the point is this close
CUBE_START_MIN, CUBE_START_MAX = 0.1, 0.15  # cube start distance (xy) from the gripper start
BOX_LOW = np.array([-scene.GRIPPER_XY_RANGE, -scene.GRIPPER_XY_RANGE, scene.CUBE_REST_Z])
BOX_HIGH = np.array([scene.GRIPPER_XY_RANGE, scene.GRIPPER_XY_RANGE, scene.GRIPPER_Z_MAX])

DEFAULT_MODULES = (mod.Module(mod.Kind.REACH), mod.Module(mod.Kind.PUSH, 0),
                   mod.Module(mod.Kind.DISTRACT, 0))


@named("StandinConfig")
@dataclasses.dataclass(frozen=True)
class StandinConfig:
    modules: tuple[mod.Module, ...] = DEFAULT_MODULES
    episode_length: int = 50
    distractor_sigma: float = 0.005

    def __post_init__(self):
        mod.validate_modules(self.modules, n_cubes=1, n_distractors=1)

    @property
    def observation_size(self) -> int:
        return 15  # gripper pos, gripper velocity, cube pos, cube - gripper, distractor pos

    @property
    def module_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.modules)


class PointPushStandin(base.ModularEnv):
    """Reach / Push(cube 0) / Distract(0) on a point mass; every op is a few vector ops."""

    def __init__(self, config: StandinConfig = StandinConfig()):
        super().__init__(config, n_cubes=1)

    def reset(self, rng: jax.Array, module: jax.Array | None = None) -> State:
        keys, module = self.episode_start(rng, module)
        gripper = jnp.asarray(scene.GRIPPER_START)
        entities = jnp.stack([gripper, self._sample_cube(keys.cubes, gripper),
                              distractors.init(keys.distractors, 1)[0]])
        info = contract.initial_info(self.modules, module,
                                     mod.sample_goals(keys.goals, self.modules), entities,
                                     entities[2:], keys.walk)
        return self._state(entities, jnp.zeros(3), info)

    def step(self, state: State, action: jax.Array) -> State:
        action = jnp.clip(action, -1.0, 1.0)
        old = state.pipeline_state
        gripper = jnp.clip(old[0] + MAX_DISPLACEMENT * action[:3], BOX_LOW, BOX_HIGH)
        cube = self._drag_cube(old[1], old[0], gripper - old[0])
        rng, dis = contract.walk_distractors(state.info, self.config.distractor_sigma)
        entities = jnp.concatenate([jnp.stack([gripper, cube]), dis])
        info = contract.advance_info(self.modules, state.info, entities, dis, rng,
                                     self.config.episode_length)
        return self._state(entities, gripper - old[0], info)

    def sensor_offset(self, module: int, offset) -> np.ndarray:
        """(obs_size,) vector that shifts the perceived position of `module`'s outcome entity
        by `offset` (see `ModularFetchArm.sensor_offset`); obs = [gripper, velocity, cube,
        cube - gripper, distractors]."""
        offset = np.asarray(offset, np.float32)
        vec = np.zeros(self.observation_size, np.float32)
        row = int(np.asarray(self.modules.source)[module])
        if row == 0:
            vec[0:3] += offset
            vec[9:12] -= offset
        elif row == 1:
            vec[6:9] += offset
            vec[9:12] += offset
        else:
            vec[12 + 3 * (row - 2):15 + 3 * (row - 2)] += offset
        return vec

    # ---- internals -----------------------------------------------------------------------------

    def _state(self, entities, velocity, info) -> State:
        gripper, cube = entities[0], entities[1]
        obs = jnp.concatenate([gripper, velocity, cube, cube - gripper, entities[2:].reshape(-1)])
        return self.make_state(entities, obs, info)

    @staticmethod
    def _drag_cube(cube, gripper, displacement):
        """The cube follows the point's xy motion (staying on the table) when the point touched it
        at the start of the step; the step that arrives does not move it, and lifting lets go."""
        touching = jnp.linalg.norm(gripper - cube) < PUSH_RADIUS
        moved = cube.at[:2].add(displacement[:2])
        moved = moved.at[:2].set(jnp.clip(moved[:2], BOX_LOW[:2], BOX_HIGH[:2]))
        return jnp.where(touching, moved, cube)

    @staticmethod
    def _sample_cube(rng, gripper):
        """xy at 10-15 cm from the gripper start, like the real env's rejection rule."""
        angle_rng, radius_rng = jax.random.split(rng)
        angle = jax.random.uniform(angle_rng, (), maxval=2 * jnp.pi)
        radius = jax.random.uniform(radius_rng, (), minval=CUBE_START_MIN, maxval=CUBE_START_MAX)
        xy = gripper[:2] + radius * jnp.array([jnp.cos(angle), jnp.sin(angle)])
        return jnp.concatenate([xy, jnp.array([scene.CUBE_REST_Z])])
