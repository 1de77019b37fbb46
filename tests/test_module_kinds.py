"""Module kinds are one table (`modules.KINDS`): the shipped rows give the shipped rules, and a
new kind added through `register_kind` alone gets a name, validation, a goal box, an outcome,
a success rule, conformance and a training run."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from curious_bench.baselines import train as tr
from curious_bench.tasks import contract, scene, standin
from curious_bench.tasks import modules as mod

# A toy kind: push the cube to a goal on the table, then back off (success also needs the
# gripper clear of the goal, Stack's rule). Nothing outside this table row knows about it.
PUSH_AWAY = mod.KindSpec(code=90, prefix="pushaway", entity=mod.CUBE,
                         goal_z=(scene.CUBE_REST_Z, scene.CUBE_REST_Z), needs_clearance=True)


@pytest.fixture
def push_away(monkeypatch):
    monkeypatch.setattr(mod.KINDS, "_items", dict(mod.KINDS._items))  # undone after the test
    mod.register_kind(PUSH_AWAY)
    return mod.Module(PUSH_AWAY.code, 0)


def test_the_shipped_table_names_and_places_every_kind():
    modules = mod.paper_modules(1)
    assert [m.name for m in modules] == ["reach", "push0", "pickplace0", "stack0on1", "distract0"]
    arrays = mod.module_arrays(modules, n_cubes=2)
    np.testing.assert_array_equal(arrays.source, [0, 1, 1, 1, 3])  # grip, cube 0 x3, distractor
    np.testing.assert_array_equal(arrays.target, [0, 0, 0, 2, 0])  # Stack sits on cube 1's row
    np.testing.assert_array_equal(arrays.on_target, [False, False, False, True, False])
    np.testing.assert_array_equal(arrays.needs_clearance, [False, False, False, True, False])
    np.testing.assert_array_equal(arrays.table_goals, [False, False, True, False, False])
    np.testing.assert_array_equal(arrays.achievable, [True, True, True, True, False])
    np.testing.assert_allclose(arrays.goal_high[:, 2], [mod.GOAL_Z_MAX, scene.CUBE_REST_Z,
                                                        mod.GOAL_Z_MAX, mod.GOAL_Z_MAX,
                                                        scene.CUBE_REST_Z])


def test_a_kind_code_or_prefix_cannot_be_taken_twice(push_away):
    with pytest.raises(ValueError, match="code 90 is already 'pushaway'"):
        mod.register_kind(mod.KindSpec(90, "other", mod.CUBE, (0.4, 0.5)))
    with pytest.raises(ValueError, match="already registered"):
        mod.register_kind(mod.KindSpec(91, "pushaway", mod.CUBE, (0.4, 0.5)))
    with pytest.raises(ValueError, match="unknown module kind 77"):
        mod.Module(77, 0).name
    with pytest.raises(ValueError, match="entity must be one of"):
        mod.KindSpec(92, "bad", "table", (0.4, 0.5))


@pytest.mark.slow
def test_a_toy_kind_added_through_the_table_alone_runs(push_away):
    config = standin.StandinConfig(modules=(mod.Module(mod.Kind.REACH), push_away),
                                   episode_length=10)
    assert config.module_names == ("reach", "pushaway0")
    with pytest.raises(ValueError, match="pushaway1 names cube 1"):
        standin.StandinConfig(modules=(mod.Module(PUSH_AWAY.code, 1),))
    env = standin.PointPushStandin(config)
    contract.check(env)

    # Its goals lie in its own box, its outcome is the cube, and its success rule is the row's.
    state = env.reset(jax.random.key(0), jnp.int32(1))
    goal, cube = state.info["goals"][1], state.info["outcomes"][1]
    assert float(goal[2]) == pytest.approx(scene.CUBE_REST_Z)
    np.testing.assert_array_equal(cube, state.pipeline_state[1])
    one = jnp.ones((), jnp.int32)
    at_goal = mod.compute_reward(env.modules, one, goal, goal, goal)[1]
    clear = mod.compute_reward(env.modules, one, goal, goal, goal + jnp.array([0.1, 0, 0]))[1]
    assert not bool(at_goal) and bool(clear)

    train = tr.make_train(env, tr.TrainConfig(n_envs=2, n_epochs=2, cycles_per_epoch=2,
                                              n_updates=2, batch_size=16, buffer_episodes=8,
                                              n_eval=4))
    _, records = jax.jit(train)(jax.random.key(1))
    assert np.asarray(records["eval_success"]).shape == (2, 2)
    assert np.all(np.isfinite(np.asarray(records["eval_success"])))
