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
def runs():
    """Ours and the original's options on the 2-cube task: one compile each."""
    ours = tasks.paper_task(0)
    return _rollout(ours), _rollout(dataclasses.replace(ours, **ORIGINAL_SETTINGS))


def test_defaults_stay_out_of_the_resolved_config_and_set_ones_enter_it():
    cell = protocol.get_protocol("quick").cells((tasks.fetch_id("4M"),), ("curious",), (0,))[0]
    text = json.dumps(protocol.resolved_config(cell, 0))  # what trial ids hash
    assert not [name for name in ORIGINAL_SETTINGS if name in text], text
    config = protocol._jsonable(dataclasses.replace(tasks.paper_task(0), cube_mass=2.0))
    assert config["cube_mass"] == 2.0


def test_original_options_take_effect(runs):
    (env, (first, states)), (env_o, (first_o, states_o)) = runs
    # Start height: the grip site starts that high above the table.
    start = scene.TABLE_TOP_Z + scene.GRIP_START_HEIGHT
    assert float(first.obs[2]) == pytest.approx(start, abs=1e-5)
    assert float(first_o.obs[2]) == pytest.approx(scene.TABLE_TOP_Z + 0.2, abs=1e-5)
    # Mass: the cubes' body mass in the model.
    cube = mujoco.mj_name2id(env_o.mj_model, mujoco.mjtObj.mjOBJ_BODY, "cube0")
    assert env_o.mj_model.body_mass[cube] == 2.0 and env.mj_model.body_mass[cube] == 0.1
    ps, ps_o = states.pipeline_state, states_o.pipeline_state
    # Grip position: ours is site_xpos (one substep old while moving), the original's is the
    # joint positions now; the outcome (Reach's achieved goal) follows the observation.
    now = np.asarray(env_o._grip_home + ps_o.qpos[:, :3])
    np.testing.assert_allclose(states_o.obs[:, :3], now, atol=1e-6)
    np.testing.assert_allclose(states_o.info["outcomes"][:, 0], now, atol=1e-6)
    np.testing.assert_allclose(states.obs[:, :3], ps.site_xpos[:, env._grip_site], atol=1e-6)
    assert np.abs(np.asarray(ps.site_xpos[:, env._grip_site] - env._grip_home - ps.qpos[:, :3])
                  ).max() > 1e-3  # the lag the option removes is there
    # Cube linear velocity (obs 10 + 9:12 for cube 0): relative to the gripper's (obs 3:6).
    dt = env_o.dt
    v = env_o._cube_qvel[0]
    np.testing.assert_allclose(states_o.obs[:, 19:22],
                               ps_o.qvel[:, v:v + 3] * dt - ps_o.qvel[:, :3] * dt, atol=1e-6)
    np.testing.assert_allclose(states.obs[:, 19:22], ps.qvel[:, v:v + 3] * dt, atol=1e-6)


@pytest.mark.parametrize("kwargs, message", [(dict(cube_mass=0.0), "cube_mass"),
                                             (dict(gripper_start_height=0.01),
                                              "gripper_start_height"),
                                             (dict(gripper_start_height=0.6),
                                              "gripper_start_height")])
def test_impossible_options_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tasks.TaskConfig(**kwargs)
