"""The task options where this task departs from the original code (`config.ORIGINAL_SETTINGS`):
each takes effect as documented when set, and at its default leaves a task's identity alone."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from curious_bench import protocol, tasks
from curious_bench.tasks import scene
from curious_bench.tasks.config import ORIGINAL_SETTINGS

ACTIONS = jnp.array([[1.0, 0.0, -1.0, 1.0], [0.0, 1.0, 0.0, -1.0], [1.0, 1.0, 1.0, 0.0]])


def _rollout(config):
    env = tasks.make(config)

    def run(key):
        first = env.reset(key)
        last, states = jax.lax.scan(lambda s, a: (env.step(s, a),) * 2, first, ACTIONS)
        return first, states

    return env, jax.jit(run)(jax.random.PRNGKey(0))


@pytest.fixture(scope="module")
def original_run():
    """The original's options on a 1-cube task (one compile; ours is every other test's)."""
    return _rollout(tasks.TaskConfig(n_cubes=1, modules=(tasks.Module(tasks.Kind.REACH),
                                                         tasks.Module(tasks.Kind.PUSH, 0)),
                                     **ORIGINAL_SETTINGS))


def test_defaults_stay_out_of_the_resolved_config_and_set_ones_enter_it():
    cell = protocol.get_protocol("quick").cells((tasks.fetch_id("4M"),), ("curious",), (0,))[0]
    text = json.dumps(protocol.resolved_config(cell, 0))  # what trial ids hash
    assert not [name for name in ORIGINAL_SETTINGS if name in text], text
    config = protocol.jsonable(dataclasses.replace(tasks.paper_task(0), cube_mass=2.0))
    assert config["cube_mass"] == 2.0


def test_original_options_take_effect(original_run):
    env, (first, states) = original_run
    # Start height: the grip site starts that high above the table (ours: GRIP_START_HEIGHT).
    assert float(first.obs[2]) == pytest.approx(scene.TABLE_TOP_Z + 0.2, abs=1e-5)
    site = first.pipeline_state.site_xpos[env._grip_site]  # MuJoCo's own kinematics agree
    assert float(site[2]) == pytest.approx(scene.TABLE_TOP_Z + 0.2, abs=1e-5)
    assert scene.GRIP_START_HEIGHT == pytest.approx(0.095)
    # Mass: the cubes' body mass in the model.
    cube = mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_BODY, "cube0")
    ours = tasks.make(tasks.TaskConfig(n_cubes=1, modules=(tasks.Module(tasks.Kind.REACH),)))
    assert env.mj_model.body_mass[cube] == 2.0 and ours.mj_model.body_mass[cube] == 0.1
    # Grip position: the joint positions now, in the observation and in the outcome (Reach's
    # achieved goal); MuJoCo's site_xpos (ours) is one substep behind while the gripper moves.
    ps = states.pipeline_state
    now = np.asarray(env._grip_home + ps.qpos[:, :3])
    np.testing.assert_allclose(states.obs[:, :3], now, atol=1e-6)
    np.testing.assert_allclose(states.info["outcomes"][:, 0], now, atol=1e-6)
    assert np.abs(np.asarray(ps.site_xpos[:, env._grip_site]) - now).max() > 1e-3
    # Cube linear velocity (obs 10 + 9:12 for cube 0): relative to the gripper's (obs 3:6).
    v = env._cube_qvel[0]
    np.testing.assert_allclose(states.obs[:, 19:22],
                               (ps.qvel[:, v:v + 3] - ps.qvel[:, :3]) * env.dt, atol=1e-6)


@pytest.mark.parametrize("kwargs, message", [(dict(cube_mass=0.0), "cube_mass"),
                                             (dict(gripper_start_height=0.01),
                                              "gripper_start_height"),
                                             (dict(gripper_start_height=0.6),
                                              "gripper_start_height")])
def test_impossible_options_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tasks.TaskConfig(**kwargs)
