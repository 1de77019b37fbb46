"""Modules as data: each is a goal space, an outcome and a reward (SPEC section 1).

A task's module set is a tuple of `Module(kind, cube, target)` records. `ModuleArrays` turns it
into arrays so that goal sampling, outcome extraction and `compute_reward` are pure, batched
functions indexed by a (traced) module id: the scaling study is a list of configs, not subclasses.

Outcomes index one "entity" table per state: row 0 is the gripper's grip site, rows 1..n_cubes the
cubes in reach, then one row per distractor.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from . import scene

EPSILON = 0.05  # success radius, metres
STACK_CLEARANCE = 1.2  # Stack also needs the gripper >= 1.2 * EPSILON away from the goal
STACK_HEIGHT = 2 * scene.CUBE_HALF
GOAL_XY_RANGE = 0.15
GOAL_Z_MAX = scene.TABLE_TOP_Z + 0.45
MOVED_THRESHOLD = 1e-3  # an outcome "moved" when any coordinate changed by more than this


class Kind(enum.IntEnum):
    REACH = 0
    PUSH = 1
    PICK_PLACE = 2
    STACK = 3
    DISTRACT = 4


class Module(NamedTuple):
    """One module. `cube` is the cube (or distractor) index; `target` is Stack's lower cube."""

    kind: Kind
    cube: int = -1
    target: int = -1

    @property
    def name(self) -> str:
        if self.kind == Kind.REACH:
            return "reach"
        if self.kind == Kind.STACK:
            return f"stack{self.cube}on{self.target}"
        prefix = {Kind.PUSH: "push", Kind.PICK_PLACE: "pickplace", Kind.DISTRACT: "distract"}
        return f"{prefix[self.kind]}{self.cube}"

    @property
    def achievable(self) -> bool:
        return self.kind != Kind.DISTRACT


def validate_modules(modules: tuple[Module, ...], n_cubes: int, n_distractors: int) -> None:
    """Raise ValueError naming the first module that cannot exist in this scene."""
    if not modules:
        raise ValueError("a task needs at least one module")
    for m in modules:
        kind = Kind(m.kind)
        if kind in (Kind.PUSH, Kind.PICK_PLACE, Kind.STACK) and not 0 <= m.cube < n_cubes:
            raise ValueError(f"module {m.name} names cube {m.cube}, but the task has "
                             f"{n_cubes} cube(s) in reach (indices 0..{n_cubes - 1})")
        if kind == Kind.STACK:
            if n_cubes < 2:
                raise ValueError(f"module {m.name}: Stack needs at least 2 cubes, the task has "
                                 f"{n_cubes}")
            if not 0 <= m.target < n_cubes or m.target == m.cube:
                raise ValueError(f"module {m.name}: the lower cube must be another existing "
                                 f"cube (0..{n_cubes - 1}, not {m.cube})")
        if kind == Kind.DISTRACT and not 0 <= m.cube < n_distractors:
            raise ValueError(f"module {m.name} names distractor {m.cube}, but the task has "
                             f"{n_distractors} distractor(s)")
    names = [m.name for m in modules]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate modules in {names}")


@struct.dataclass
class ModuleArrays:
    """The module set as arrays, for jit. Leaves have a leading axis of N modules."""

    kind: jax.Array  # (N,) int32
    source: jax.Array  # (N,) int32: entity row whose position is the module's outcome
    target: jax.Array  # (N,) int32: entity row of Stack's lower cube (0 otherwise)
    goal_low: jax.Array  # (N, 3)
    goal_high: jax.Array  # (N, 3)
    achievable: jax.Array  # (N,) bool

    @property
    def num_modules(self) -> int:
        return self.kind.shape[0]


def module_arrays(modules: tuple[Module, ...], n_cubes: int) -> ModuleArrays:
    gx, gy, _ = scene.GRIPPER_START
    r = GOAL_XY_RANGE
    rows = []
    for m in modules:
        kind = Kind(m.kind)
        source = {Kind.REACH: 0, Kind.DISTRACT: 1 + n_cubes + m.cube}.get(kind, 1 + m.cube)
        z_hi = scene.CUBE_REST_Z if kind in (Kind.PUSH, Kind.DISTRACT) else GOAL_Z_MAX
        target = 1 + m.target if kind == Kind.STACK else 0
        rows.append((int(kind), source, target, (gx - r, gy - r, scene.CUBE_REST_Z),
                     (gx + r, gy + r, z_hi), m.achievable))
    kind, source, target, low, high, ach = zip(*rows)
    return ModuleArrays(
        kind=jnp.asarray(kind, jnp.int32), source=jnp.asarray(source, jnp.int32),
        target=jnp.asarray(target, jnp.int32), goal_low=jnp.asarray(np.array(low), jnp.float32),
        goal_high=jnp.asarray(np.array(high), jnp.float32), achievable=jnp.asarray(ach))


def sample_goals(rng: jax.Array, arrays: ModuleArrays) -> jax.Array:
    """One goal per module, (N, 3): g ~ U(-1, 1)^3 mapped into each module's goal box."""
    u = jax.random.uniform(rng, arrays.goal_low.shape, minval=-1.0, maxval=1.0)
    mid = 0.5 * (arrays.goal_low + arrays.goal_high)
    half = 0.5 * (arrays.goal_high - arrays.goal_low)
    return mid + half * u


def put_on_table(rng: jax.Array, goals: jax.Array, arrays: ModuleArrays, p: float) -> jax.Array:
    """With probability `p`, independently per Pick&Place module, its goal's height becomes the
    resting cube height (FetchPickAndPlace puts half its goals on the table: an all-air goal
    space is a hard exploration problem for HER on its own)."""
    on_table = (jax.random.uniform(rng, goals.shape[:1]) < p) & (arrays.kind == Kind.PICK_PLACE)
    return goals.at[:, 2].set(jnp.where(on_table, scene.CUBE_REST_Z, goals[:, 2]))


def outcomes(arrays: ModuleArrays, entities: jax.Array) -> jax.Array:
    """Each module's achieved outcome (N, 3), from the entity table (E, 3)."""
    return entities[arrays.source]


def track_goals(arrays: ModuleArrays, goals: jax.Array, entities: jax.Array) -> jax.Array:
    """Stack goals follow the lower cube: its position + one cube height, re-read every step."""
    stack_goal = entities[arrays.target] + jnp.array([0.0, 0.0, STACK_HEIGHT])
    return jnp.where((arrays.kind == Kind.STACK)[:, None], stack_goal, goals)


def compute_reward(arrays: ModuleArrays, module: jax.Array, achieved: jax.Array,
                   goal: jax.Array, gripper: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Sparse reward (0 success, -1 otherwise) and success for module ids `module`.

    Batched by broadcasting: `module` has shape B, `achieved`, `goal`, `gripper` shape B + (3,).
    This is the one reward both `step` and hindsight relabelling call.
    """
    close = jnp.linalg.norm(achieved - goal, axis=-1) < EPSILON
    clear = jnp.linalg.norm(gripper - goal, axis=-1) >= STACK_CLEARANCE * EPSILON
    is_stack = arrays.kind[module] == Kind.STACK
    success = close & (clear | ~is_stack)
    return success.astype(jnp.float32) - 1.0, success


def all_successes(arrays: ModuleArrays, achieved: jax.Array, goals: jax.Array,
                  gripper: jax.Array) -> jax.Array:
    """Success of every module at once: achieved, goals (..., N, 3), gripper (..., 3) ->
    (..., N)."""
    ids = jnp.arange(arrays.num_modules)
    return compute_reward(arrays, ids, achieved, goals, gripper[..., None, :])[1]


def moved(initial: jax.Array, current: jax.Array) -> jax.Array:
    """Per module: did its outcome move by more than MOVED_THRESHOLD in any coordinate?"""
    return jnp.any(jnp.abs(current - initial) > MOVED_THRESHOLD, axis=-1)


# ---- module-set builders -------------------------------------------------------------------

def paper_modules(n_distractors: int = 0) -> tuple[Module, ...]:
    """The appendix's M1..M4 (+ distractors): Reach, Push(0), PickPlace(0), Stack(0 on 1)."""
    return (Module(Kind.REACH), Module(Kind.PUSH, 0), Module(Kind.PICK_PLACE, 0),
            Module(Kind.STACK, 0, 1)) + distractor_modules(n_distractors)


def distractor_modules(n_distractors: int) -> tuple[Module, ...]:
    return tuple(Module(Kind.DISTRACT, d) for d in range(n_distractors))


def achievable_series(n_modules: int) -> tuple[tuple[Module, ...], int]:
    """The first `n_modules` of a fixed growth order over up to 3 cubes, and the cubes it needs.

    Reach, push0, pickplace0, stack0on1 (the paper's four), then push1, pickplace1, stack1on0,
    then push2, pickplace2, stack2on0, stack2on1, stack0on2, stack1on2 (13 at most).
    """
    order = [Module(Kind.REACH), Module(Kind.PUSH, 0), Module(Kind.PICK_PLACE, 0),
             Module(Kind.STACK, 0, 1), Module(Kind.PUSH, 1), Module(Kind.PICK_PLACE, 1),
             Module(Kind.STACK, 1, 0), Module(Kind.PUSH, 2), Module(Kind.PICK_PLACE, 2),
             Module(Kind.STACK, 2, 0), Module(Kind.STACK, 2, 1), Module(Kind.STACK, 0, 2),
             Module(Kind.STACK, 1, 2)]
    if not 1 <= n_modules <= len(order):
        raise ValueError(f"the achievable series has 1..{len(order)} modules, not {n_modules}")
    chosen = tuple(order[:n_modules])
    cubes_needed = max([1] + [max(m.cube, m.target) + 1 for m in chosen])
    return chosen, cubes_needed
