"""A scripted, state-feedback controller for every achievable module.

It proves the physics can do each module (tests/test_scripted.py) and is a reference "expert".
It is stateless: each step's phase is read off the state, so it runs under jit/vmap/scan.
Push goals are reached by carrying the cube (success only asks where the cube ends up).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from . import scene
from .fetch_arm import MAX_DISPLACEMENT, ModularFetchArm
from .modules import SCRIPTED

OPEN, CLOSE = 1.0, -1.0
_HOVER = 0.06  # approach height above a cube / a stack goal
_ALIGN = 0.008  # xy alignment before descending
_CARRY_SPEED = 0.5  # move a held cube at half speed
_GRASPED_OPENING = 0.037  # finger joint below this with the cube at the grip site: held
_RELEASED_OPENING = 0.045  # finger joint above this: the cube is let go


def _move_towards(grip, target, speed=1.0):
    return jnp.clip((target - grip) / MAX_DISPLACEMENT, -speed, speed)


def scripted_action(env: ModularFetchArm, state) -> jax.Array:
    info = state.info
    m = info["module"]
    strategy = env.modules.scripted[m]
    grip = info["gripper"]
    goal = info["goals"][m]
    cube = info["outcomes"][m]
    # Mean of the two finger joints: a held cube can sit off-centre, opening one finger more.
    opening = jnp.mean(state.pipeline_state.qpos[3:5])

    def act(target, finger, speed=1.0):
        return jnp.concatenate([_move_towards(grip, target, speed), jnp.array([finger])])

    # Reach: go to the goal.
    reach = act(goal, OPEN)

    # Grasp the module's cube: hover, align, descend, close.
    to_cube = cube - grip
    aligned = jnp.linalg.norm(to_cube[:2]) < _ALIGN
    at_cube = aligned & (jnp.abs(to_cube[2]) < 0.01)
    held = (jnp.linalg.norm(to_cube) < 0.025) & (opening < _GRASPED_OPENING)
    hover = cube + jnp.array([0.0, 0.0, _HOVER])
    approach = jnp.where(aligned, act(cube, OPEN), act(hover, OPEN))
    grasp = jnp.where(at_cube, act(cube, CLOSE), approach)

    # Pick & place / push: carry the held cube to the goal, lifting first when far.
    lift = jnp.maximum(goal[2], scene.CUBE_REST_Z + 0.03)
    far = jnp.linalg.norm((goal - cube)[:2]) > 0.02
    carry_target = jnp.where(far, jnp.array([goal[0], goal[1], lift]), goal)
    # Steer the cube, not the grip site: a held cube may sit a little off the site.
    offset = -to_cube
    carry = jnp.where(held, act(carry_target + offset, CLOSE, _CARRY_SPEED), grasp)

    # Stack: carry above the goal, descend onto it, release, then move clear upwards.
    above_goal = goal + jnp.array([0.0, 0.0, _HOVER])
    over = jnp.linalg.norm((goal - cube)[:2]) < _ALIGN
    stack_carry = jnp.where(over, act(goal + offset, CLOSE, _CARRY_SPEED),
                            act(above_goal + offset, CLOSE, _CARRY_SPEED))
    placed = (jnp.linalg.norm((goal - cube)[:2]) < 0.015) & (jnp.abs((goal - cube)[2]) < 0.008)
    # Open in place first; lifting while the fingers still grip drags the cube off the stack.
    released = opening > _RELEASED_OPENING
    release = jnp.where(released, act(grip + jnp.array([0.0, 0.0, 0.05]), OPEN), act(grip, OPEN))
    stack = jnp.where(placed, release, jnp.where(held, stack_carry, grasp))

    idle = act(grip, OPEN)  # distractors: nothing to do
    by_strategy = {"reach": reach, "carry": carry, "stack": stack, "idle": idle}
    return jnp.stack([by_strategy[name] for name in SCRIPTED])[strategy]


def scripted_episode(env: ModularFetchArm, rng: jax.Array, module) -> tuple:
    """One scripted episode: final-step success and, per step, the module's outcome, the grip
    site and the two finger joints (what `left_the_grasp` reads). Pure: jit/vmap it."""
    state = env.reset(rng, module)

    def step(s, _):
        s = env.step(s, scripted_action(env, s))
        return s, (s.info["outcomes"][module], s.info["gripper"], s.pipeline_state.qpos[3:5])

    state, trace = jax.lax.scan(step, state, None, length=env.config.episode_length)
    return state.metrics["success"], trace


def left_the_grasp(env: ModularFetchArm, module: int, cube, grip, fingers):
    """(..., T) traces -> (..., T) bool: the cube is lifted but not held, i.e. its centre is not
    between the two finger planes or not within 3 cm of the grip site."""
    lifted = cube[..., 2] > env.modules.goal_low[module, 2] + 0.02
    offset = cube - grip
    between = (offset[..., 1] < fingers[..., 0]) & (-offset[..., 1] < fingers[..., 1])
    near = jnp.linalg.norm(offset, axis=-1) < 0.03
    return lifted & ~(between & near)
