"""Modules as data: each is a goal space, an outcome and a reward (SPEC section 1).

A task's module set is a tuple of `Module(kind, cube, target)` records. `ModuleArrays` turns it
into arrays so that goal sampling, outcome extraction and `compute_reward` are pure, batched
functions indexed by a (traced) module id: the scaling study is a list of configs, not subclasses.

Outcomes index one "entity" table per state: row 0 is the gripper's grip site, rows 1..n_cubes the
cubes in reach, then one row per distractor.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from curious_bench.core.registry import Registry

from . import scene

EPSILON = 0.05  # success radius, metres
STACK_CLEARANCE = 1.2  # Stack also needs the gripper >= 1.2 * EPSILON away from the goal
STACK_HEIGHT = 2 * scene.CUBE_HALF
GOAL_XY_RANGE = 0.15
GOAL_Z_MAX = scene.TABLE_TOP_Z + 0.45
MOVED_THRESHOLD = 1e-3  # an outcome "moved" when any coordinate changed by more than this




class Kind(enum.IntEnum):
    """The codes of the shipped kinds. A module stores its kind's code (part of a trial's id),
    and `KINDS` says what the code means; a new kind is one `register_kind` call."""

    REACH = 0
    PUSH = 1
    PICK_PLACE = 2
    STACK = 3
    DISTRACT = 4


# What a module's `cube` index names, and so whose position its outcome is.
GRIP, CUBE, DISTRACTOR = "grip", "cube", "distractor"
# How the scripted reference controller (scripted.py) pursues a kind's goal.
SCRIPTED = ("reach", "carry", "stack", "idle")


@dataclasses.dataclass(frozen=True)
class KindSpec:
    """One row of the module-kind table: everything a kind's rules need, in one place."""

    code: int  # stored in Module.kind and in every trial's config: never reuse one
    prefix: str  # module names: prefix, then the cube index (and `on` + target for Stack)
    entity: str  # GRIP, CUBE or DISTRACTOR: what `cube` indexes and whose position is the outcome
    goal_z: tuple[float, float]  # goal box heights; xy is the shared table square
    needs_target: bool = False  # a second, lower cube; the goal sits on it and follows it
    needs_clearance: bool = False  # success also needs the gripper >= STACK_CLEARANCE * EPSILON
    table_goals: bool = False  # TaskConfig.table_goal_p puts this share of its goals on the table
    achievable: bool = True
    scripted: str = "carry"  # one of SCRIPTED

    def __post_init__(self):
        if self.entity not in (GRIP, CUBE, DISTRACTOR):
            raise ValueError(f"kind {self.prefix}: entity must be one of grip, cube, distractor, "
                             f"not {self.entity!r}")
        if self.scripted not in SCRIPTED:
            raise ValueError(f"kind {self.prefix}: scripted must be one of {SCRIPTED}, "
                             f"not {self.scripted!r}")
        if self.needs_target and self.entity != CUBE:
            raise ValueError(f"kind {self.prefix}: only a cube kind can sit on a target cube")

    def module_name(self, m: "Module") -> str:
        if self.entity == GRIP:
            return self.prefix
        on = f"on{m.target}" if self.needs_target else ""
        return f"{self.prefix}{m.cube}{on}"


_REST, _AIR = (scene.CUBE_REST_Z, scene.CUBE_REST_Z), (scene.CUBE_REST_Z, GOAL_Z_MAX)
KINDS: Registry[KindSpec] = Registry("module kind")


def register_kind(spec: KindSpec) -> KindSpec:
    """Add a module kind; its code and prefix must be new (SPEC section 1's kinds are below)."""
    taken = {KINDS.get(p).code: p for p in KINDS}
    if spec.code in taken and taken[spec.code] != spec.prefix:
        raise ValueError(f"kind code {spec.code} is already {taken[spec.code]!r}")
    return KINDS.register(spec.prefix, spec)


for _spec in (KindSpec(Kind.REACH, "reach", GRIP, _AIR, scripted="reach"),
              KindSpec(Kind.PUSH, "push", CUBE, _REST),
              KindSpec(Kind.PICK_PLACE, "pickplace", CUBE, _AIR, table_goals=True),
              KindSpec(Kind.STACK, "stack", CUBE, _AIR, needs_target=True, needs_clearance=True,
                       scripted="stack"),
              KindSpec(Kind.DISTRACT, "distract", DISTRACTOR, _REST, achievable=False,
                       scripted="idle")):
    register_kind(_spec)


def kind_spec(code: int) -> KindSpec:
    """The table row of kind `code` (a ValueError naming the known codes otherwise)."""
    for prefix in KINDS:
        if KINDS.get(prefix).code == code:
            return KINDS.get(prefix)
    known = ", ".join(f"{KINDS.get(p).code} ({p})" for p in KINDS)
    raise ValueError(f"unknown module kind {code!r}; known: {known}")


class Module(NamedTuple):
    """One module: a kind code, the cube (or distractor) index, and Stack's lower cube.

    Attributes:
        kind: the kind's code (`Kind`; part of a trial's id).
        cube: the cube (or distractor) index; -1 for a kind without one (Reach).
        target: Stack's lower cube; -1 for the other kinds.
    """

    kind: int
    cube: int = -1
    target: int = -1

    @property
    def spec(self) -> KindSpec:
        """The kind's table row (`kind_spec`)."""
        return kind_spec(self.kind)

    @property
    def name(self) -> str:
        """Its name: the kind's prefix, the cube index (not Reach's), and Stack's `on` + target."""
        return self.spec.module_name(self)

    @property
    def achievable(self) -> bool:
        """Whether the agent can achieve it (False for distractor modules)."""
        return self.spec.achievable


def normalise(m) -> Module:
    """A module from a tuple; shipped kinds carry their `Kind` code, so configs built from
    plain ints compare and print the same."""
    code = int(m[0])
    kind_spec(code)
    return Module(Kind(code) if code in {int(k) for k in Kind} else code, *m[1:])


def validate_modules(modules: tuple[Module, ...], n_cubes: int, n_distractors: int) -> None:
    """Raise ValueError naming the first module that cannot exist in this scene."""
    if not modules:
        raise ValueError("a task needs at least one module")
    for m in modules:
        spec = m.spec
        if spec.entity == CUBE and not 0 <= m.cube < n_cubes:
            raise ValueError(f"module {m.name} names cube {m.cube}, but the task has "
                             f"{n_cubes} cube(s) in reach (indices 0..{n_cubes - 1})")
        if spec.needs_target:
            if n_cubes < 2:
                raise ValueError(f"module {m.name}: {spec.prefix.capitalize()} needs at least 2 "
                                 f"cubes, the task has {n_cubes}")
            if not 0 <= m.target < n_cubes or m.target == m.cube:
                raise ValueError(f"module {m.name}: the lower cube must be another existing "
                                 f"cube (0..{n_cubes - 1}, not {m.cube})")
        if spec.entity == DISTRACTOR and not 0 <= m.cube < n_distractors:
            raise ValueError(f"module {m.name} names distractor {m.cube}, but the task has "
                             f"{n_distractors} distractor(s)")
    names = [m.name for m in modules]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate modules in {names}")


@struct.dataclass
class ModuleArrays:
    """The module set as arrays, for jit. Leaves have a leading axis of N modules; the flags are
    the kind table's columns, so traced code never compares kind codes."""

    kind: jax.Array  # (N,) int32 kind code
    source: jax.Array  # (N,) int32: entity row whose position is the module's outcome
    target: jax.Array  # (N,) int32: entity row of the lower cube (0 without one)
    goal_low: jax.Array  # (N, GOAL_SIZE)
    goal_high: jax.Array  # (N, GOAL_SIZE)
    achievable: jax.Array  # (N,) bool
    on_target: jax.Array  # (N,) bool: the goal sits on the target cube and follows it
    needs_clearance: jax.Array  # (N,) bool
    table_goals: jax.Array  # (N,) bool
    scripted: jax.Array  # (N,) int32 index into SCRIPTED

    @property
    def num_modules(self) -> int:
        return self.kind.shape[0]


def module_arrays(modules: tuple[Module, ...], n_cubes: int) -> ModuleArrays:
    gx, gy, _ = scene.GRIPPER_START
    r = GOAL_XY_RANGE
    first_row = {GRIP: lambda m: 0, CUBE: lambda m: 1 + m.cube,
                 DISTRACTOR: lambda m: 1 + n_cubes + m.cube}
    rows = []
    for m in modules:
        spec = m.spec
        z_lo, z_hi = spec.goal_z
        rows.append((int(spec.code), first_row[spec.entity](m),
                     1 + m.target if spec.needs_target else 0,
                     (gx - r, gy - r, z_lo), (gx + r, gy + r, z_hi), spec.achievable,
                     spec.needs_target, spec.needs_clearance, spec.table_goals,
                     SCRIPTED.index(spec.scripted)))
    (kind, source, target, low, high, ach, on_target, clearance, table,
     scripted) = zip(*rows)
    return ModuleArrays(
        kind=jnp.asarray(kind, jnp.int32), source=jnp.asarray(source, jnp.int32),
        target=jnp.asarray(target, jnp.int32), goal_low=jnp.asarray(np.array(low), jnp.float32),
        goal_high=jnp.asarray(np.array(high), jnp.float32), achievable=jnp.asarray(ach),
        on_target=jnp.asarray(on_target), needs_clearance=jnp.asarray(clearance),
        table_goals=jnp.asarray(table), scripted=jnp.asarray(scripted, jnp.int32))


def sample_goals(rng: jax.Array, arrays: ModuleArrays) -> jax.Array:
    """One goal per module, (N, GOAL_SIZE): g ~ U(-1, 1)^3 mapped into each module's goal box."""
    u = jax.random.uniform(rng, arrays.goal_low.shape, minval=-1.0, maxval=1.0)
    mid = 0.5 * (arrays.goal_low + arrays.goal_high)
    half = 0.5 * (arrays.goal_high - arrays.goal_low)
    return mid + half * u


def put_on_table(rng: jax.Array, goals: jax.Array, arrays: ModuleArrays, p: float) -> jax.Array:
    """With probability `p`, independently per table-goal module (Pick&Place), its goal's height
    becomes the resting cube height (FetchPickAndPlace puts half its goals on the table: an
    all-air goal space is a hard exploration problem for HER on its own)."""
    on_table = (jax.random.uniform(rng, goals.shape[:1]) < p) & arrays.table_goals
    return goals.at[:, 2].set(jnp.where(on_table, scene.CUBE_REST_Z, goals[:, 2]))


def outcomes(arrays: ModuleArrays, entities: jax.Array) -> jax.Array:
    """Each module's achieved outcome (N, 3), from the entity table (E, 3)."""
    return entities[arrays.source]


def track_goals(arrays: ModuleArrays, goals: jax.Array, entities: jax.Array) -> jax.Array:
    """Goals on a target cube (Stack) follow it: its position + one cube height, re-read every
    step."""
    stack_goal = entities[arrays.target] + jnp.array([0.0, 0.0, STACK_HEIGHT])
    return jnp.where(arrays.on_target[:, None], stack_goal, goals)


def compute_reward(arrays: ModuleArrays, module: jax.Array, achieved: jax.Array,
                   goal: jax.Array, gripper: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Sparse reward (0 success, -1 otherwise) and success for module ids `module`.

    Batched by broadcasting: `module` has shape B, `achieved`, `goal`, `gripper` shape
    B + (GOAL_SIZE,).
    This is the one reward both `step` and hindsight relabelling call.
    """
    close = jnp.linalg.norm(achieved - goal, axis=-1) < EPSILON
    clear = jnp.linalg.norm(gripper - goal, axis=-1) >= STACK_CLEARANCE * EPSILON
    success = close & (clear | ~arrays.needs_clearance[module])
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
