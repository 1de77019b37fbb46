"""TaskConfig: everything that defines a task variant, as a frozen, validated record."""

from __future__ import annotations

import dataclasses

from curious_bench.core.identity import added_field, named

from . import modules as mod
from . import physics, scene

MAX_CUBES = 3
MAX_DISTRACTORS = 24  # slots on the distractor lattice (see distractors.py)


@named("TaskConfig")
@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """One task variant, as a frozen, validated record.

    `cube_mass`, `gripper_start_height`, `grip_from_qpos` and `relative_cube_velocity` are where
    this task departs from the original code (SPEC section 1): each default is ours, and the
    learnability benchmark's fidelity ablation sets the original's (`ORIGINAL_SETTINGS`), one
    per row.

    Attributes:
        n_cubes: cubes in reach, 1..3.
        n_distractors: distractor cubes, 0..24 (the slots on the distractor lattice).
        modules: the task's modules, checked against its cubes and distractors.
        episode_length: control steps per episode.
        distractor_sigma: the distractors' random-walk step per axis per control step, metres.
        physics: the scene's physics settings (a task id's version pins them).
        table_goal_p: share of Pick&Place goals put on the table (`modules.put_on_table`); 0 in
            every registered task (all goals in the air, as the original); the learnability
            benchmark's FetchPickAndPlace-style variant uses 0.5.
        cube_mass: kg; the original's is 2 kg.
        gripper_start_height: grip-site height above the table at reset, metres; the original
            starts 0.2 m above the table.
        grip_from_qpos: the grip position (observation and outcome) from the joint positions at
            the end of the step; off, from MuJoCo's site_xpos, which after mjx.step is one
            substep old (up to ~1 cm).
        relative_cube_velocity: cube linear velocity relative to the gripper's, as Fetch and
            the original; off, absolute.
        backend: the physics engine (`tasks.physics.BACKENDS`): MJX, or MuJoCo's C engine. The
            same task on either, but not the same floats, so it is part of a trial's identity.

    Raises:
        ValueError: an invalid value or combination, at construction.
    """

    n_cubes: int = 2
    n_distractors: int = 0
    modules: tuple[mod.Module, ...] = mod.paper_modules(0)
    episode_length: int = 50
    distractor_sigma: float = 0.005
    physics: scene.PhysicsSettings = scene.PhysicsSettings()
    # Fields added after trials existed (`added_field`). legacy: the value before the option
    # existed, a literal so ids never move with a default.
    table_goal_p: float = added_field(0.0, legacy=0.0)
    cube_mass: float = added_field(scene.CUBE_MASS, legacy=0.1)
    gripper_start_height: float = added_field(scene.GRIP_START_HEIGHT, legacy=0.095)
    grip_from_qpos: bool = added_field(False)
    relative_cube_velocity: bool = added_field(False)
    backend: str = added_field("mjx")

    def __post_init__(self):
        if not 1 <= self.n_cubes <= MAX_CUBES:
            raise ValueError(f"n_cubes must be in 1..{MAX_CUBES}, got {self.n_cubes}")
        if not 0 <= self.n_distractors <= MAX_DISTRACTORS:
            raise ValueError(f"n_distractors must be in 0..{MAX_DISTRACTORS}, "
                             f"got {self.n_distractors}")
        if self.episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {self.episode_length}")
        if not 0.0 <= self.table_goal_p <= 1.0:
            raise ValueError(f"table_goal_p must be in [0, 1], got {self.table_goal_p}")
        if not self.cube_mass > 0:
            raise ValueError(f"cube_mass must be > 0, got {self.cube_mass}")
        low, high = scene.PALM_MIN_Z - scene.TABLE_TOP_Z + scene.GRIP_SITE_OFFSET_Z, \
            scene.GRIPPER_Z_MAX - scene.TABLE_TOP_Z + scene.GRIP_SITE_OFFSET_Z
        if not low <= self.gripper_start_height <= high:
            raise ValueError(f"gripper_start_height must be in [{low:.3f}, {high:.3f}] m, "
                             f"got {self.gripper_start_height}")
        if self.backend not in physics.BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(physics.BACKENDS)}, "
                             f"got {self.backend!r}")
        if self.distractor_sigma < 0:
            raise ValueError(f"distractor_sigma must be >= 0, got {self.distractor_sigma}")
        object.__setattr__(self, "modules", tuple(mod.normalise(m) for m in self.modules))
        mod.validate_modules(self.modules, self.n_cubes, self.n_distractors)

    @property
    def module_names(self) -> tuple[str, ...]:
        """Each module's name ("reach", "push0", "stack0on1", ...), in order."""
        return tuple(m.name for m in self.modules)

    @property
    def observation_size(self) -> int:
        """The observation's length: 10 + 15 per cube in reach + 3 per distractor."""
        return 10 + 15 * self.n_cubes + 3 * self.n_distractors


# The original code's value of each option above that departs from it (SPEC section 1).
ORIGINAL_SETTINGS = {"cube_mass": 2.0, "gripper_start_height": 0.2, "grip_from_qpos": True,
                     "relative_cube_velocity": True}


def paper_task(n_distractors: int = 0, **kwargs) -> TaskConfig:
    """The appendix's task: its 4 modules with 2 cubes in reach, plus distractor modules.

    Args:
        n_distractors: distractor modules (one distractor cube each).
        **kwargs (Any): other `TaskConfig` fields.

    Returns:
        The task's config.
    """
    return TaskConfig(n_cubes=2, n_distractors=n_distractors,
                      modules=mod.paper_modules(n_distractors), **kwargs)


def achievable_task(n_modules: int, n_distractors: int = 0, **kwargs) -> TaskConfig:
    """The first modules of the achievable series, plus distractor modules.

    Args:
        n_modules: how many of the series' modules (`modules.achievable_series`: 1..13, with
            the cubes they need).
        n_distractors: distractor modules (one distractor cube each).
        **kwargs (Any): other `TaskConfig` fields.

    Returns:
        The task's config.
    """
    modules, cubes = mod.achievable_series(n_modules)
    return TaskConfig(n_cubes=cubes, n_distractors=n_distractors,
                      modules=modules + mod.distractor_modules(n_distractors), **kwargs)


def single_module_task(module: mod.Module, n_cubes: int | None = None, **kwargs) -> TaskConfig:
    """One cube module alone: a learnability task (is this module learnable at all, and at what
    cost?), without other modules competing for updates.

    Args:
        module: the module.
        n_cubes: cubes in reach (None: the ones `module` needs).
        **kwargs: other `TaskConfig` fields.

    Returns:
        The task's config.
    """
    n_cubes = max(module.cube, module.target) + 1 if n_cubes is None else n_cubes
    return TaskConfig(n_cubes=n_cubes, modules=(module,), **kwargs)


def push_task(n_push: int, n_distractors: int = 0, **kwargs) -> TaskConfig:
    """Reach, Push of each of `n_push` cubes, plus `n_distractors` distractor modules: the cube
    modules a CPU budget can learn (Pick&Place and Stack need far more; docs/results.md)."""
    modules = ((mod.Module(mod.Kind.REACH),)
               + tuple(mod.Module(mod.Kind.PUSH, c) for c in range(n_push))
               + mod.distractor_modules(n_distractors))
    return TaskConfig(n_cubes=n_push, n_distractors=n_distractors, modules=modules, **kwargs)
