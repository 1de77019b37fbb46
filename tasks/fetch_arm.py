"""The Modular Goal Fetch Arm: a `base.ModularEnv` (brax's `Env` / `State` interface) whose
physics is MuJoCo's, on the backend its config names (`tasks.physics`: MJX, or the C engine
through `mujoco.batch`). `state.pipeline_state` is the physics state (the `mjx.Data` on MJX, a
`physics.CState` on C); either has `qpos`, `qvel` and `site_xpos`.

`state.info` carries what a multi-goal agent needs, all as arrays:
  module      () int32    the active module id
  goals       (N, 3)      one goal per module (Stack goals re-tracked every step)
  outcomes    (N, 3)      each module's achieved outcome now
  outcomes0   (N, 3)      ... at the episode start
  moved       (N,) bool   did each outcome move during the episode (prioritized interest replay)
  gripper     (3,)        grip-site position (Stack's success needs it)
  distractors (D, 3)      virtual distractor positions
  steps       () int32    control steps since reset
  truncation  () float32  1.0 at the time limit: the episode ends but is never terminal
  rng         PRNG key    for the distractors' walk
`done` is always 0: Fetch episodes only truncate (bootstrap through the time limit).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax import math as brax_math
from brax.envs.base import State

from . import base, contract, distractors, physics, scene
from . import modules as mod
from .config import TaskConfig

MAX_DISPLACEMENT = 0.05  # one action of norm 1 per axis moves the gripper target 5 cm
CUBE_MIN_SEPARATION = 0.1  # cubes start >= 10 cm (xy) from the gripper and from each other
CUBE_START_RANGE = 0.15
_CUBE_CANDIDATES = 64


class ModularFetchArm(base.ModularEnv):
    """A gripper, `n_cubes` cubes in reach, `n_distractors` virtual distractors, N modules.

    Args:
        config: the task (`tasks.make` builds it from an id).
    """

    renderable = True  # tasks.render draws its MuJoCo scene

    def __init__(self, config: TaskConfig):
        super().__init__(config, config.n_cubes)
        self.mj_model = mujoco.MjModel.from_xml_string(
            scene.build_mjcf(config.n_cubes, config.physics, cube_mass=config.cube_mass))
        # The model as brax's MJX System held it, so that the records made through brax are
        # reproduced bitwise: brax's loader set the range of every unlimited joint to
        # (-inf, inf) in the MjModel (and every array of the model became a jax array).
        m = self.mj_model
        m.jnt_range[m.jnt_limited != 1, :] = np.array([-np.inf, np.inf])
        self.backend_name = config.backend
        self.n_substeps = config.physics.n_substeps
        self.physics = physics.make(config.backend, m, self.n_substeps)
        self._timestep = jnp.asarray(m.opt.timestep, jnp.float32)
        self._grip_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "grip")
        self._cube_qpos = [int(m.jnt_qposadr[m.joint(f"cube{i}").id])
                           for i in range(config.n_cubes)]
        self._cube_qvel = [int(m.jnt_dofadr[m.joint(f"cube{i}").id]) for i in range(config.n_cubes)]
        self._grip_home = jnp.asarray(scene.GRIPPER_START) + jnp.asarray(
            [0.0, 0.0, scene.GRIP_SITE_OFFSET_Z])
        self._ctrl_low = jnp.asarray(m.actuator_ctrlrange[:3, 0])
        self._ctrl_high = jnp.asarray(m.actuator_ctrlrange[:3, 1])

    # ---- public API ----------------------------------------------------------------------------

    @property
    def dt(self) -> jax.Array:
        """Seconds per control step (float32, as brax's PipelineEnv computed it)."""
        return self._timestep * self.n_substeps

    def reset(self, rng: jax.Array, module: jax.Array | None = None) -> State:
        """A fresh episode: new cube and distractor positions, new goals, and a module.

        `module` is the agent's choice; if None it is drawn uniformly.
        """
        keys, module = self.episode_start(rng, module)
        q = jnp.asarray(self.mj_model.qpos0)
        q = q.at[3:5].set(scene.FINGER_OPEN / 2)  # fingers half open
        if self.config.gripper_start_height != scene.GRIP_START_HEIGHT:  # default: the body's
            q = q.at[2].set(self.config.gripper_start_height - scene.GRIP_START_HEIGHT)
        for i, xy in enumerate(self._sample_cube_xy(keys.cubes)):
            a = self._cube_qpos[i]
            q = q.at[a:a + 7].set(jnp.concatenate(
                [xy, jnp.array([scene.CUBE_REST_Z, 1.0, 0.0, 0.0, 0.0])]))
        ps = self.physics.init(q)
        dis = distractors.init(keys.distractors, self.config.n_distractors)
        entities = self._entities(ps, dis)
        goals = mod.sample_goals(keys.goals, self.modules)
        if self.config.table_goal_p > 0:  # a key of its own: other tasks keep their streams
            goals = mod.put_on_table(jax.random.fold_in(keys.goals, 1), goals, self.modules,
                                     self.config.table_goal_p)
        info = contract.initial_info(self.modules, module, goals, entities, dis, keys.walk)
        return self.make_state(ps, self._obs(ps, dis), info)

    def step(self, state: State, action: jax.Array) -> State:
        action = jnp.clip(action, -1.0, 1.0)
        ps = state.pipeline_state
        target = jnp.clip(ps.qpos[:3] + MAX_DISPLACEMENT * action[:3],
                          self._ctrl_low, self._ctrl_high)
        finger = 0.5 * scene.FINGER_OPEN * (1.0 + action[3])
        ctrl = jnp.concatenate([target, jnp.stack([finger, finger])])
        ps = self.physics.step(ps, ctrl)
        rng, dis = contract.walk_distractors(state.info, self.config.distractor_sigma)
        info = contract.advance_info(self.modules, state.info, self._entities(ps, dis), dis, rng,
                                     self.config.episode_length)
        return self.make_state(ps, self._obs(ps, dis), info)

    # ---- internals -----------------------------------------------------------------------------

    def sensor_offset(self, module: int, offset) -> np.ndarray:
        """(obs_size,) vector that, added to an observation, shifts the perceived position of
        `module`'s outcome entity by `offset` (3,): its own position dims and every relative
        position that involves it (a sensory perturbation: the true state is unchanged)."""
        offset = np.asarray(offset, np.float32)
        vec = np.zeros(self.observation_size, np.float32)
        row = int(np.asarray(self.modules.source)[module])
        n_cubes = self.config.n_cubes
        if row == 0:  # the grip site: its position, and every cube's position relative to it
            vec[0:3] += offset
            for i in range(n_cubes):
                vec[10 + 15 * i + 3:10 + 15 * i + 6] -= offset
        elif row <= n_cubes:  # a cube: its position and its position relative to the grip
            base = 10 + 15 * (row - 1)
            vec[base:base + 6] += np.tile(offset, 2)
        else:  # a distractor: its position only
            base = 10 + 15 * n_cubes + 3 * (row - 1 - n_cubes)
            vec[base:base + 3] += offset
        return vec

    def _grip(self, ps) -> jax.Array:
        """The grip site's position: the gripper body sits on three slide joints, so it is the
        body's start plus the joint positions, current after the step; site_xpos is the
        kinematics of the step's last substep's start (one substep old)."""
        if self.config.grip_from_qpos:
            return self._grip_home + ps.qpos[:3]
        return ps.site_xpos[self._grip_site]

    def _entities(self, ps, dis) -> jax.Array:
        """(1 + n_cubes + D, 3): grip site, cubes in reach, distractors."""
        cubes = [ps.qpos[a:a + 3] for a in self._cube_qpos]
        return jnp.concatenate([jnp.stack([self._grip(ps)] + cubes), dis])

    def _obs(self, ps, dis) -> jax.Array:
        dt = self.dt
        grip, grip_vel = self._grip(ps), ps.qvel[:3] * dt
        parts = [grip, grip_vel, ps.qpos[3:5], ps.qvel[3:5] * dt]
        for a, v in zip(self._cube_qpos, self._cube_qvel):
            # Traced in the order the parts appear (as before the options existed).
            pos = ps.qpos[a:a + 3]
            relative, euler = pos - grip, brax_math.quat_to_euler(ps.qpos[a + 3:a + 7])
            vel = ps.qvel[v:v + 3] * dt
            if self.config.relative_cube_velocity:
                vel = vel - grip_vel
            parts += [pos, relative, euler, vel, ps.qvel[v + 3:v + 6] * dt]
        parts.append(dis.reshape(-1))
        return jnp.concatenate(parts)

    def _sample_cube_xy(self, rng: jax.Array) -> list[jax.Array]:
        """Cube xy by rejection: within the start range, >= 10 cm from gripper and each other.

        Each cube takes the first of a fixed number of candidates that fits (jit-friendly
        rejection). If none fits, it takes a corner of the start square instead; that corner is
        >= 10 cm from the gripper but not checked against the other cubes.
        """
        centre = jnp.asarray(scene.GRIPPER_START[:2])
        placed = [centre]
        corners = centre + CUBE_START_RANGE * jnp.array([[1, 1], [-1, -1], [1, -1], [-1, 1]])
        for i, key in enumerate(jax.random.split(rng, self.config.n_cubes)):
            cand = centre + jax.random.uniform(key, (_CUBE_CANDIDATES, 2),
                                               minval=-CUBE_START_RANGE, maxval=CUBE_START_RANGE)
            dist = jnp.linalg.norm(cand[:, None] - jnp.stack(placed)[None], axis=-1)
            ok = jnp.all(dist >= CUBE_MIN_SEPARATION, axis=1)
            choice = jnp.where(ok.any(), cand[jnp.argmax(ok)], corners[i])
            placed.append(choice)
        return placed[1:]
