"""MJCF of the Modular Goal Fetch Arm scene: a floating two-finger gripper, a table, cubes.

The gripper is a body on three slide joints driven by stiff position actuators (the cheap stand-in
for Fetch's mocap-driven end effector, SPEC section 1). Every contact the task needs is listed as an
explicit pair, and all other collisions are off: MJX pays for every candidate contact, so this keeps
the physics cost proportional to what the modules can use. Distractor cubes are not in the physics
model at all (they are a pure-JAX random walk); `render_distractors` adds collision-free mocap
bodies for pictures only.
"""

from __future__ import annotations

import dataclasses

from curious_bench.core.identity import named

TABLE_TOP_Z = 0.4
CUBE_HALF = 0.025
CUBE_REST_Z = TABLE_TOP_Z + CUBE_HALF
GRIPPER_START = (0.0, 0.0, 0.525)
# The grip site sits between the fingers, 3 cm below the palm: a grasped cube's centre is there.
GRIP_SITE_OFFSET_Z = -0.03
FINGER_LENGTH = 0.04
FINGER_RADIUS = 0.01
FINGER_OPEN = 0.06  # finger joint range [0, FINGER_OPEN]; a held cube stops them at ~0.035
# Lowest palm height: fingertips 2 mm above the table (a joint limit replaces finger-table contact).
PALM_MIN_Z = TABLE_TOP_Z + 0.002 + FINGER_LENGTH + FINGER_RADIUS
CUBE_MASS = 0.1  # kg (the original's: 2 kg; TaskConfig.cube_mass)
# The grip site's height above the table at reset with the gripper body at GRIPPER_START.
GRIP_START_HEIGHT = round(GRIPPER_START[2] + GRIP_SITE_OFFSET_Z - TABLE_TOP_Z, 6)  # 0.095
GRIPPER_XY_RANGE = 0.25  # reach of the gripper around its start, metres
GRIPPER_Z_MAX = TABLE_TOP_Z + 0.5


@named("PhysicsSettings")
@dataclasses.dataclass(frozen=True)
class PhysicsSettings:
    """Simulation settings. The defaults are the task ids' current version (`-v2`), the coarsest
    at which the scripted grasp, lift and stack work as well as at the finer `PHYSICS_V1`.

    Measured with the scripted controller (docs/tasks.md, "Physics settings";
    `python benchmarks/scripted_settings.py`). At 0.01 s x 4 substeps with the default
    impratio of 1, a lifted cube creeps out of the grasp or is squeezed out in 2-5 % of
    episodes; impratio 0.5 (softer finger-cube contacts, like compliant finger pads) holds it
    as well as 0.005 s x 8 does. 2 line-search iterations grasp as well as 4 and cost less.
    """

    timestep: float = 0.01
    n_substeps: int = 4  # control period = timestep * n_substeps = 0.04 s
    solver_iterations: int = 4
    ls_iterations: int = 2
    # Ratio of frictional to normal constraint impedance (MuJoCo's `impratio`). With pyramidal
    # cones it scales every contact row's softness: < 1 is softer.
    impratio: float = 0.5

    def __post_init__(self):
        for name, low in (("timestep", 0.0), ("impratio", 0.0)):
            if not getattr(self, name) > low:
                raise ValueError(f"{name} must be > {low}, got {getattr(self, name)}")
        for name in ("n_substeps", "solver_iterations", "ls_iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def control_dt(self) -> float:
        return self.timestep * self.n_substeps


# Each task-id version's physics, frozen (tasks/registry.py): change the defaults above and add a
# version here, never edit one. -v1 has 2x the substeps of -v2 and the same grasp quality.
PHYSICS_V1 = PhysicsSettings(timestep=0.005, n_substeps=8, solver_iterations=4, ls_iterations=4,
                             impratio=1.0)
PHYSICS_V2 = PhysicsSettings(timestep=0.01, n_substeps=4, solver_iterations=4, ls_iterations=2,
                             impratio=0.5)


def _cube_bodies(n_cubes: int, mass: float) -> str:
    colors = ["0.85 0.2 0.2 1", "0.2 0.4 0.85 1", "0.2 0.7 0.3 1"]
    return "\n".join(
        f"""    <body name="cube{i}" pos="{0.1 * (i + 1)} 0 {CUBE_REST_Z}">
      <freejoint name="cube{i}"/>
      <geom name="cube{i}" type="box" size="{CUBE_HALF} {CUBE_HALF} {CUBE_HALF}" mass="{mass}"
            rgba="{colors[i % len(colors)]}"/>
    </body>"""
        for i in range(n_cubes)
    )


def _distractor_bodies(n: int) -> str:
    return "\n".join(
        f"""    <body name="distractor{d}" mocap="true" pos="0.5 {0.06 * d - 0.3} {CUBE_REST_Z}">
      <geom type="box" size="{CUBE_HALF} {CUBE_HALF} {CUBE_HALF}" contype="0" conaffinity="0"
            rgba="0.6 0.6 0.6 1"/>
    </body>"""
        for d in range(n)
    )


def _contact_pairs(n_cubes: int) -> str:
    pairs = [("table", f"cube{i}") for i in range(n_cubes)]
    pairs += [(f"cube{i}", f"cube{j}") for i in range(n_cubes) for j in range(i + 1, n_cubes)]
    pairs += [(f, f"cube{i}") for i in range(n_cubes) for f in ("finger_l", "finger_r")]
    return "\n".join(f'    <pair geom1="{a}" geom2="{b}"/>' for a, b in pairs)


def build_mjcf(n_cubes: int, physics: PhysicsSettings, render_distractors: int = 0,
               cube_mass: float = CUBE_MASS) -> str:
    """The scene as an MJCF string. `render_distractors` > 0 is for rendering only."""
    gx, gy, gz = GRIPPER_START
    z_lo, z_hi = PALM_MIN_Z - gz, GRIPPER_Z_MAX - gz
    r = GRIPPER_XY_RANGE
    return f"""<mujoco model="modular_goal_fetch_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{physics.timestep}" iterations="{physics.solver_iterations}"
          ls_iterations="{physics.ls_iterations}" impratio="{physics.impratio}"
          solver="Newton" cone="pyramidal"/>
  <default>
    <geom contype="0" conaffinity="0" friction="1 0.005 0.0001" condim="3"/>
  </default>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.9 0.9 0.9 1"/>
    <!-- The table top is a plane (plane-box contacts are much cheaper in MJX than box-box);
         its legs are drawn as a box without contacts. -->
    <geom name="table" type="plane" pos="0.1 0 {TABLE_TOP_Z}" size="0.6 0.45 0.05"
          rgba="0.55 0.4 0.3 1"/>
    <geom name="table_body" type="box" pos="0.1 0 {TABLE_TOP_Z / 2 - 0.001}"
          size="0.6 0.45 {TABLE_TOP_Z / 2 - 0.001}" rgba="0.5 0.36 0.27 1"/>
    <body name="gripper" pos="{gx} {gy} {gz}" gravcomp="1">
      <joint name="grip_x" type="slide" axis="1 0 0" range="{-r} {r}" damping="85"/>
      <joint name="grip_y" type="slide" axis="0 1 0" range="{-r} {r}" damping="85"/>
      <joint name="grip_z" type="slide" axis="0 0 1" range="{z_lo} {z_hi}" damping="85"/>
      <geom name="palm" type="box" size="0.015 0.08 0.01" mass="0.4" rgba="0.3 0.3 0.3 1"/>
      <site name="grip" pos="0 0 {GRIP_SITE_OFFSET_Z}" size="0.005"/>
      <body name="finger_l" gravcomp="1">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 {FINGER_OPEN}" damping="25"/>
        <geom name="finger_l" type="capsule" fromto="0 0 0 0 0 {-FINGER_LENGTH}"
              size="{FINGER_RADIUS}" mass="0.1" rgba="0.2 0.2 0.2 1"/>
      </body>
      <body name="finger_r" gravcomp="1">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 {FINGER_OPEN}" damping="25"/>
        <geom name="finger_r" type="capsule" fromto="0 0 0 0 0 {-FINGER_LENGTH}"
              size="{FINGER_RADIUS}" mass="0.1" rgba="0.2 0.2 0.2 1"/>
      </body>
    </body>
{_cube_bodies(n_cubes, cube_mass)}
{_distractor_bodies(render_distractors)}
  </worldbody>
  <contact>
{_contact_pairs(n_cubes)}
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="3000" ctrlrange="{-r} {r}"/>
    <position name="grip_y" joint="grip_y" kp="3000" ctrlrange="{-r} {r}"/>
    <position name="grip_z" joint="grip_z" kp="3000" ctrlrange="{z_lo} {z_hi}"/>
    <position name="finger_l" joint="finger_l" kp="300" ctrlrange="0 {FINGER_OPEN}"
              forcerange="-10 10"/>
    <position name="finger_r" joint="finger_r" kp="300" ctrlrange="0 {FINGER_OPEN}"
              forcerange="-10 10"/>
  </actuator>
</mujoco>"""
