"""The task family: registry, configs, module data, resets, and numerical health."""

import dataclasses
import warnings

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from curious_bench import tasks
from curious_bench.core.errors import UserError
from curious_bench.tasks import modules as mod
from curious_bench.tasks import scene, standin
from curious_bench.tasks.wrappers import EpisodeResetWrapper

# ---- registry and configs ------------------------------------------------------------------------


def test_registry_covers_the_required_tasks():
    ids = set(tasks.list_tasks())
    assert "ModularFetch-4M-v2" in ids
    assert {f"ModularFetch-4M{d}D-v2" for d in (2, 4, 6)} <= ids
    assert "ModularFetch-10A-v2" in ids
    assert tasks.task_config("ModularFetch-10A-v2").n_cubes == 3


def test_every_version_keeps_its_ids_and_only_the_physics_differs():
    from curious_bench.tasks import registry, scene

    ids = tasks.list_tasks()
    for stem in ("4M", "4M6D", "10A"):
        old, new = (tasks.task_config(tasks.fetch_id(stem, v)) for v in (1, 2))
        assert old.physics == scene.PHYSICS_V1 and new.physics == scene.PHYSICS_V2
        assert old.physics != new.physics
        assert dataclasses.replace(old, physics=new.physics) == new
    # each version's settings are frozen, so records made on them keep their meaning; the
    # defaults (what TaskConfig() gets) are the latest version's
    assert scene.PHYSICS_V1 == scene.PhysicsSettings(0.005, 8, 4, 4, impratio=1.0)
    assert scene.PHYSICS_V2 == scene.PhysicsSettings(0.01, 4, 4, 2, impratio=0.5)
    assert registry.PHYSICS_VERSIONS[registry.LATEST_VERSION] == scene.PhysicsSettings()
    assert ids[0] == tasks.fetch_id("4M") and registry.LATEST_VERSION == 2
    # Every stem at every version: 4M, 4M1D..4M12D, 1A..13A, 1A1D..1A15D, R2P4D, Push0,
    # PickPlace0, PickPlace0T50, Push0With2Cubes, Push0With4DCubes.
    assert len([i for i in ids if i.endswith("-v1") and i.startswith("ModularFetch")]) == 47


@pytest.mark.parametrize("stem, record", [
    ("Push0", "learnability_push0.json"), ("PickPlace0", "learnability_pickplace0.json"),
    ("PickPlace0T50", "learnability_pickplace0_table50.json")])
def test_single_module_tasks_are_the_learnability_records_tasks(stem, record, benchmark_script):
    """The registered single-module tasks are the tasks the legacy learnability records ran on
    (their JSON holds the TaskConfig's repr of its day, without the fields added since), so new
    runs of them continue those records."""
    import json
    import pathlib

    from curious_bench.core.identity import identity_repr

    importer = benchmark_script("import_legacy_records", "tools")
    path = pathlib.Path(__file__).parents[1] / "leaderboard" / "legacy" / "learnability" / record
    config = tasks.task_config(tasks.fetch_id(stem))
    assert json.loads(path.read_text())["task"] in (importer.record_repr(config),
                                                    identity_repr(config))


def test_impossible_physics_settings_raise_value_error():
    from curious_bench.tasks import scene

    for kwargs in (dict(timestep=0.0), dict(n_substeps=0), dict(ls_iterations=0),
                   dict(impratio=0.0)):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            scene.PhysicsSettings(**kwargs)


def test_unknown_task_lists_what_exists():
    with pytest.raises(UserError,
                       match="unknown task 'ModularFetch-99M-v2'; known: .*ModularFetch-4M-v2"):
        tasks.make("ModularFetch-99M-v2")


@pytest.mark.parametrize("kwargs, message", [
    (dict(n_cubes=0, modules=(mod.Module(mod.Kind.REACH),)), "n_cubes"),
    (dict(n_cubes=1, modules=(mod.Module(mod.Kind.STACK, 0, 1),)), "Stack needs at least 2"),
    (dict(n_distractors=-1), "n_distractors"),
    (dict(n_cubes=2, modules=(mod.Module(mod.Kind.PUSH, 2),)), "cube 2"),
    (dict(n_cubes=2, modules=(mod.Module(mod.Kind.DISTRACT, 0),)), "distractor 0"),
    (dict(modules=()), "at least one module"),
])
def test_impossible_configs_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tasks.TaskConfig(**kwargs)


FETCH_TASKS = [t for t in tasks.list_tasks() if t not in tasks.registry.STANDIN_IDS]


def test_standin_is_registered_with_the_same_interface():
    env = tasks.make(tasks.registry.STANDIN_ID)
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    assert state.obs.shape == (env.observation_size,)
    assert state.info["goals"].shape == (env.num_modules, 3)


@pytest.mark.parametrize("task_id", FETCH_TASKS)
def test_every_task_traces_to_documented_shapes(task_id):
    """Abstract evaluation (no compile) of reset and step for every registered task."""
    env = tasks.make(task_id)
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    n = env.num_modules
    assert state.obs.shape == (env.config.observation_size,)
    config = env.config
    assert config.observation_size == 10 + 15 * config.n_cubes + 3 * config.n_distractors
    assert state.info["goals"].shape == (n, 3) and state.info["outcomes"].shape == (n, 3)
    stepped = jax.eval_shape(env.step, state, jax.ShapeDtypeStruct((4,), jnp.float32))
    assert jax.tree.structure(stepped) == jax.tree.structure(state)


def test_paper_task_observation_is_40_dims():
    assert tasks.task_config("ModularFetch-4M-v2").observation_size == 40
    assert tasks.task_config("ModularFetch-4M4D-v2").observation_size == 52


# ---- compiled behaviour: one task per distinct physics model, plus the most distractors ---------

# The paper task (2 cubes) is compiled by the fixtures below; these add 1 and 3 cubes and the
# largest distractor count.
# The 3-cube task runs on the frozen -v1 physics, so each version's settings compile too.
COMPILED = ["ModularFetch-1A-v2", "ModularFetch-10A-v1", "ModularFetch-4M12D-v2"]


@pytest.mark.slow
@pytest.mark.parametrize("task_id", COMPILED)
def test_reset_and_step_jit_once_and_stay_finite(task_id):
    env = tasks.make(task_id)
    chex.clear_trace_counter()  # the counter is per function, shared by all envs
    reset = jax.jit(chex.assert_max_traces(env.reset, n=1))
    step = jax.jit(chex.assert_max_traces(env.step, n=1))
    state = reset(jax.random.PRNGKey(1))
    rng = jax.random.PRNGKey(2)
    for _ in range(3):
        rng, key = jax.random.split(rng)
        state = step(state, jax.random.uniform(key, (4,), minval=-1, maxval=1))
    state = reset(jax.random.PRNGKey(3))  # a second reset/step must not retrace
    state = step(state, jnp.zeros(4))
    assert state.obs.shape == (env.config.observation_size,)
    assert np.all(np.isfinite(state.obs))
    assert float(state.done) == 0.0


# ---- modules as data -----------------------------------------------------------------------------


def test_compute_reward_known_answers():
    config = tasks.paper_task(1)
    arrays = mod.module_arrays(config.modules, config.n_cubes)
    goal = jnp.array([0.1, 0.0, 0.5])
    near, far = goal + jnp.array([0.03, 0.0, 0.0]), goal + jnp.array([0.06, 0.0, 0.0])
    grip_far, grip_on = goal + jnp.array([0.0, 0.0, 0.1]), goal
    names = config.module_names
    reach, stack = names.index("reach"), names.index("stack0on1")
    r, s = mod.compute_reward(arrays, jnp.array([reach, reach, stack, stack]),
                              jnp.stack([near, far, near, near]), goal,
                              jnp.stack([grip_far, grip_far, grip_far, grip_on]))
    np.testing.assert_array_equal(s, [True, False, True, False])
    np.testing.assert_array_equal(r, [0.0, -1.0, 0.0, -1.0])


def test_goals_lie_in_each_module_goal_space():
    config = tasks.paper_task(2)
    arrays = mod.module_arrays(config.modules, config.n_cubes)
    goals = jax.vmap(mod.sample_goals, in_axes=(0, None))(
        jax.random.split(jax.random.PRNGKey(0), 500), arrays)
    assert np.all(goals >= arrays.goal_low - 1e-6) and np.all(goals <= arrays.goal_high + 1e-6)
    push = config.module_names.index("push0")
    np.testing.assert_allclose(goals[:, push, 2], arrays.goal_low[push, 2])  # on the table
    pick = config.module_names.index("pickplace0")
    assert np.ptp(goals[:, pick, 2]) > 0.3  # in the air too


def test_achievable_series_grows_one_module_at_a_time():
    previous = ()
    for n in range(1, 14):
        modules, cubes = mod.achievable_series(n)
        assert modules[:-1] == previous and len(modules) == n
        mod.validate_modules(modules, cubes, 0)
        previous = modules
    with pytest.raises(ValueError):
        mod.achievable_series(14)


# ---- resets, distractors, long random rollouts ---------------------------------------------------


@pytest.fixture(scope="module")
def random_rollout(paper_env):
    """64 env slots x 160 steps (10 240 env steps) of random actions with real auto-resets: per
    step the obs, goals, module, distractors, truncation, outcomes and the cubes' positions, and
    `start_cubes`, the cubes' positions after the first reset."""
    env = EpisodeResetWrapper(paper_env)

    def cubes(s):
        return jnp.stack([s.pipeline_state.qpos[:, a:a + 3] for a in paper_env._cube_qpos], 1)

    def rollout(rng):
        state = jax.vmap(env.reset)(jax.random.split(rng, 64))

        def body(s, key):
            actions = jax.random.uniform(key, (64, 4), minval=-1.0, maxval=1.0)
            s = jax.vmap(env.step)(s, actions)
            return s, dict(obs=s.obs, goals=s.info["goals"], module=s.info["module"],
                           distractors=s.info["distractors"], truncation=s.info["truncation"],
                           outcomes=s.info["outcomes"], cubes=cubes(s))

        steps = jax.lax.scan(body, state, jax.random.split(rng, 160))[1]
        return dict(steps, start_cubes=cubes(state))

    return jax.device_get(jax.jit(rollout)(jax.random.PRNGKey(0)))


@pytest.mark.slow
def test_no_nan_over_ten_thousand_random_steps(random_rollout):
    obs = random_rollout["obs"]
    assert obs.shape[0] * obs.shape[1] >= 10_000
    assert np.all(np.isfinite(obs))


def test_each_episode_of_a_slot_gets_new_goals_and_modules(random_rollout):
    goals, module, truncation = (random_rollout[k] for k in ("goals", "module", "truncation"))
    ends = np.where(truncation[:, 0] > 0)[0]
    assert len(ends) == 3  # steps 50, 100, 150 end episodes
    # Index t (the ending step) already holds the new episode, t - 1 the old one's last step.
    # Compare the fixed goals (reach, push0, pickplace0; Stack's goal tracks its cube anyway).
    for t in ends:
        assert np.all(np.any(goals[t, :, :3] != goals[t - 1, :, :3], axis=(1, 2)))
        assert np.all(goals[t + 1, :, :3] == goals[t, :, :3])  # and stay within an episode
    starts = np.concatenate([[0], ends + 1])
    assert len(np.unique(module[starts], axis=0)) > 1  # modules drawn anew, too


def test_distractors_walk_out_of_reach_and_apart(random_rollout):
    distractors = random_rollout["distractors"]
    step = np.linalg.norm(np.diff(distractors, axis=0)[..., :2], axis=-1)
    assert 0.002 < np.median(step[step > 0]) < 0.02  # sigma = 5 mm per axis
    assert np.all(distractors[..., 0] > 0.4)  # beyond the gripper's reach (|x| <= 0.25)
    pair = np.linalg.norm(distractors[..., :, None, :2] - distractors[..., None, :, :2], axis=-1)
    off_diagonal = ~np.eye(distractors.shape[2], dtype=bool)
    assert pair[..., off_diagonal].min() >= 0.05 - 1e-6


def test_cubes_start_apart_and_in_range(random_rollout):
    # 256 starts: the first reset of each of the 64 slots and the 3 auto-resets after it (the
    # ending step already holds the new episode)
    ends = np.where(random_rollout["truncation"][:, 0] > 0)[0]
    starts = np.concatenate([random_rollout["start_cubes"][None], random_rollout["cubes"][ends]])
    cube0, cube1 = (starts[..., i, :].reshape(-1, 3) for i in (0, 1))
    assert len(cube0) == 256
    assert np.all(np.abs(cube0[:, :2]) <= 0.15) and np.all(np.abs(cube1[:, :2]) <= 0.15)
    assert np.all(np.linalg.norm(cube0[:, :2], axis=1) >= 0.1)
    assert np.all(np.linalg.norm(cube1[:, :2] - cube0[:, :2], axis=1) >= 0.1 - 1e-6)


def test_episode_end_keeps_the_finished_steps_reward_and_success():
    """At the time-limit step the wrapper returns the new episode's observation, but the
    reward and success of the step that finished, exactly what the unwrapped env returned.
    The wrapper only sees the env contract, so the cheap stand-in shows it (Reach, with a
    controller that flies to the goal); the real env's resets are the test above."""
    env = standin.PointPushStandin(standin.StandinConfig(modules=(mod.Module(mod.Kind.REACH),),
                                                         episode_length=20))
    wrapped = EpisodeResetWrapper(env)

    def to_goal(state):
        grip = state.info["gripper"]
        move = jnp.clip((env.active_goal(state) - grip) / standin.MAX_DISPLACEMENT, -1.0, 1.0)
        return jnp.concatenate([move, jnp.zeros(1)])

    def run(rng):
        a, b = env.reset(rng), wrapped.reset(rng)  # the same reset (the wrapper adds final_obs)

        def body(carry, _):
            a, b = carry
            a, b = env.step(a, to_goal(a)), wrapped.step(b, to_goal(b))
            return (a, b), (a.reward, a.metrics["success"], a.obs, b.reward,
                            b.metrics["success"], b.obs, b.info["final_obs"])

        return jax.lax.scan(body, (a, b), None, env.config.episode_length)[1]

    keys = jax.random.split(jax.random.PRNGKey(5), 32)
    out = jax.device_get(jax.jit(jax.vmap(run))(keys))
    raw_r, raw_s, raw_obs, r, s, obs, final = (np.asarray(x)[:, -1] for x in out)
    assert raw_s.mean() > 0.5  # the finished episodes mostly succeeded
    np.testing.assert_array_equal(r, raw_r)
    np.testing.assert_array_equal(s, raw_s)
    # The wrapper draws its resets from the state's rng, so the distractor's random walk (the
    # last 3 dims) parts ways with the raw env's; the gripper and cube do not.
    scene_dims = env.observation_size - 3
    np.testing.assert_array_equal(final[:, :scene_dims], raw_obs[:, :scene_dims])  # finished...
    assert np.all(np.any(obs[:, :scene_dims] != raw_obs[:, :scene_dims], axis=-1))  # ...new


def test_table_goals_put_pickplace_goals_on_the_table_only():
    arrays = mod.module_arrays(mod.paper_modules(1), n_cubes=2)
    goals = jax.vmap(lambda k: mod.sample_goals(k, arrays))(
        jax.random.split(jax.random.PRNGKey(0), 2000))
    keys = jax.random.split(jax.random.PRNGKey(1), 2000)
    half = np.asarray(jax.vmap(lambda k, g: mod.put_on_table(k, g, arrays, 0.5))(keys, goals))
    goals = np.asarray(goals)
    pick = mod.paper_modules(1).index(mod.Module(mod.Kind.PICK_PLACE, 0))
    others = [m for m in range(goals.shape[1]) if m != pick]
    np.testing.assert_array_equal(half[:, others], goals[:, others])  # no other module moves
    np.testing.assert_array_equal(half[:, pick, :2], goals[:, pick, :2])  # only the height
    on_table = half[:, pick, 2] == np.float32(scene.CUBE_REST_Z)
    assert 0.45 < on_table.mean() < 0.55
    assert np.all(half[~on_table, pick, 2] == goals[~on_table, pick, 2])
    with pytest.raises(ValueError, match="table_goal_p"):
        tasks.TaskConfig(table_goal_p=1.5)


def test_fetch_sensor_offset_moves_the_entity_and_its_relative_positions(paper_env):
    """Observation layout: grip 0:3, then 15 per cube (pos, pos - grip, euler, vel, ang vel)
    from 10, then 3 per distractor (paper_env: 2 cubes, 2 distractors)."""
    off = (0.1, -0.2, 0.3)
    names = list(paper_env.config.module_names)
    reach = paper_env.sensor_offset(names.index("reach"), off)
    np.testing.assert_allclose(reach[0:3], off)
    np.testing.assert_allclose(reach[13:16], np.negative(off))  # cube 0 - grip
    np.testing.assert_allclose(reach[28:31], np.negative(off))  # cube 1 - grip
    assert np.count_nonzero(reach) == 9
    cube0 = paper_env.sensor_offset(names.index("pickplace0"), off)
    np.testing.assert_allclose(cube0[10:16], np.tile(off, 2))
    assert np.count_nonzero(cube0) == 6
    d1 = paper_env.sensor_offset(names.index("distract1"), off)
    np.testing.assert_allclose(d1[43:46], off)
    assert np.count_nonzero(d1) == 3 and paper_env.observation_size == 46


def test_making_a_task_warns_about_nothing():
    # The env steps MJX directly: brax's deprecated System/PipelineEnv path, which warned on
    # every env built, is gone (pyproject no longer filters its notice).
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = tasks.make("ModularFetch-4M-v2")
    assert [str(w.message) for w in caught] == []
    assert env.backend == "mjx" and env.action_size == 4 and env.num_modules == 4


def test_both_envs_share_one_base_and_brax_state():
    from brax.envs.base import Env, State

    from curious_bench.tasks import base

    for task_id in ("ModularFetch-1A-v2", "PointPush-Standin-v1"):
        env = tasks.make(task_id)
        assert isinstance(env, base.ModularEnv) and isinstance(env, Env)
        state = jax.jit(env.reset)(jax.random.key(0))
        assert isinstance(state, State) and state.obs.shape == (env.observation_size,)
