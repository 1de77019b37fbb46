"""Flat HER (the `her-flat` agent): its goal layout's features, relabelling and joint reward, and
an end-to-end run under jit(vmap) on the stand-in task."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from curious_bench.baselines import agents, ddpg, goal_layouts, networks, replay
from curious_bench.baselines import train as tr
from curious_bench.tasks import modules as mod
from curious_bench.tasks import standin

T, N, D, E = 10, 3, 5, 6  # synthetic episodes: horizon, modules, obs size, episodes


@pytest.fixture(scope="module")
def env():
    return standin.PointPushStandin()


def test_flat_features_known_answer():
    norm = networks.InputNorm(
        networks.RunningNorm(jnp.arange(D, dtype=jnp.float32), jnp.full((D,), 4.0), jnp.ones(D)),
        networks.RunningNorm(jnp.array([[1.0, 2, 3], [0, 0, 0], [-1, -1, -1]]),
                             jnp.array([[1.0, 1, 1], [0.25, 0.25, 0.25], [1e-6, 1e-6, 1e-6]]),
                             jnp.ones((N, 3))))
    obs = jnp.array([2.0, 1, 2, 3, 40])
    goal = jnp.array([[2.0, 2, 2], [0.5, -0.5, 0], [-1.0, -1.0, -0.99]])
    x = goal_layouts.flat_features(norm, obs, jnp.int32(1), goal)
    expected_obs = [1.0, 0, 0, 0, 5]  # (obs - mean) / 2, clipped at 5
    # rows by their own stats: std 1, 0.5, and the 0.01 floor (then clipped at 5)
    expected_goal = [1.0, 0, -1, 1, -1, 0, 0, 0, 1]
    np.testing.assert_allclose(x, expected_obs + expected_goal, atol=1e-5)
    assert goal_layouts.FLAT.input_size(D, N) == x.shape[-1] == D + 3 * N  # no one-hot
    other = goal_layouts.flat_features(norm, obs, jnp.int32(2), goal)
    np.testing.assert_array_equal(x, other)  # the module id is not an input


def _synthetic_buffer():
    """Outcome of module i at step t of episode e is (e, t, i); goals (100 + e, t, i)."""
    e, t, i = np.meshgrid(np.arange(E), np.arange(T + 1), np.arange(N), indexing="ij")
    outcomes = np.stack([e, t, i], -1).astype(np.float32)
    episodes = replay.Episodes(
        obs=jnp.zeros((E, T + 1, D)), actions=jnp.zeros((E, T, 4)),
        outcomes=jnp.asarray(outcomes), gripper=jnp.zeros((E, T + 1, 3)),
        goals=jnp.asarray(outcomes + np.array([100.0, 0, 0])),
        module=jnp.arange(E, dtype=jnp.int32) % N, moved=jnp.ones((E, N), bool))
    return replay.add(replay.init(E + 2, T, D, N), episodes)


def test_flat_relabelling_uses_one_future_step_for_all_modules():
    buffer = _synthetic_buffer()
    batch = goal_layouts.flat_relabel(buffer, jax.random.key(0), 4000,
                                      lambda *a: mod.compute_reward(_arrays(), *a))
    ep, t, ft, rel = (np.asarray(a) for a in (batch.episode, batch.t, batch.future_t,
                                              batch.relabelled))
    goal, next_goal = np.asarray(batch.goal), np.asarray(batch.next_goal)
    assert goal.shape == next_goal.shape == (4000, N, 3)
    assert np.all(ep < E)  # stored slots only
    assert abs(rel.mean() - 0.8) < 0.03
    r = rel
    assert np.all((ft[r] > t[r]) & (ft[r] <= T))
    for i in range(N):  # every module's goal is the outcome at the same (episode, t')
        np.testing.assert_array_equal(goal[r, i], np.stack([ep[r], ft[r], np.full(r.sum(), i)], -1))
    np.testing.assert_array_equal(next_goal[r], goal[r])
    np.testing.assert_array_equal(goal[~r, :, 0], np.repeat(100.0 + ep[~r, None], N, 1))
    np.testing.assert_array_equal(goal[~r, :, 1], np.repeat(t[~r, None], N, 1))
    np.testing.assert_array_equal(next_goal[~r, :, 1], np.repeat(t[~r, None] + 1, N, 1))
    assert len(set(zip(ep[r], ft[r]))) > 20  # t' varies over samples
    with pytest.raises(ValueError, match="module descriptor"):
        goal_layouts.flat_relabel(buffer, jax.random.key(0), 8,
                                  lambda *a: mod.compute_reward(_arrays(), *a),
                                  train_module=jnp.zeros(8, jnp.int32))


def _arrays():
    return mod.module_arrays(standin.DEFAULT_MODULES, n_cubes=1)


def test_flat_rewards_recomputed_jointly():
    # Outcomes random walk near the goals, so some transitions satisfy all, some only a few.
    key = jax.random.key(3)
    walk = 0.02 * jax.random.normal(key, (E, T + 1, N, 3)).cumsum(1)
    goals = jnp.zeros((E, T + 1, N, 3))
    buffer = replay.add(replay.init(E, T, D, N), replay.Episodes(
        obs=jnp.zeros((E, T + 1, D)), actions=jnp.zeros((E, T, 4)), outcomes=walk,
        gripper=jnp.zeros((E, T + 1, 3)), goals=goals, module=jnp.zeros(E, jnp.int32),
        moved=jnp.ones((E, N), bool)))
    arrays = _arrays()
    batch = goal_layouts.flat_relabel(buffer, jax.random.key(4), 3000,
                                      lambda *a: mod.compute_reward(arrays, *a))
    achieved = np.asarray(walk)[np.asarray(batch.episode), np.asarray(batch.t) + 1]
    close = np.linalg.norm(achieved - np.asarray(batch.next_goal), axis=-1) < mod.EPSILON
    expected = np.where(close.all(-1), 0.0, -1.0)
    np.testing.assert_array_equal(batch.reward, expected)
    rel = np.asarray(batch.relabelled)
    original = ~rel
    assert (expected[original] == 0).any() and (expected[original] == -1).any()
    assert close[original & (expected == -1)].any()  # some modules close, not all: still -1
    one_step = rel & (np.asarray(batch.future_t) == np.asarray(batch.t) + 1)
    assert one_step.any() and np.all(expected[one_step] == 0.0)


def test_flat_reward_matches_all_successes_with_stack():
    arrays = mod.module_arrays(mod.paper_modules(2), n_cubes=2)  # includes Stack's clearance rule
    n = arrays.num_modules
    k1, k2, k3 = jax.random.split(jax.random.key(5), 3)
    goal = jax.random.uniform(k1, (500, n, 3), maxval=0.1)
    near = jax.random.uniform(k3, (500, 1, 1)) < 0.5  # half the samples near every goal
    achieved = goal + jnp.where(near, 0.01, 0.05) * jax.random.normal(k2, goal.shape)
    gripper = jax.random.uniform(k3, (500, 3), maxval=0.2)
    reward, success = goal_layouts.flat_reward(lambda *a: mod.compute_reward(arrays, *a),
                                               achieved, goal, gripper)
    each = np.asarray(mod.all_successes(arrays, achieved, goal, gripper))
    np.testing.assert_array_equal(success, each.all(-1))
    np.testing.assert_array_equal(reward, each.all(-1) - 1.0)
    assert np.asarray(success).any() and not np.asarray(success).all()


def test_flat_normaliser_updates_every_goal_row():
    norm = networks.input_norm_init(D, N)
    goal = jax.random.normal(jax.random.key(6), (64, N, 3)) + jnp.arange(N)[:, None]
    new = goal_layouts.flat_norm_update(norm, jnp.ones((64, D)), jnp.zeros(64, jnp.int32), goal)
    np.testing.assert_array_equal(new.goal.count, 64.0)
    np.testing.assert_allclose(new.goal.mean, np.asarray(goal).mean(0), atol=1e-5)


FLAT_CONFIG = tr.TrainConfig(n_envs=2, n_epochs=2, cycles_per_epoch=2, n_updates=3, batch_size=16,
                             buffer_episodes=8, n_eval=4)


def test_her_flat_runs_end_to_end_under_vmap(env):
    agent = agents.get("her-flat")
    assert agent.goal_layout == "flat"
    small = agents.Agent("her-flat-small", "test size", selector=agent.selector,
                         goal_layout="flat", actor_critic=ddpg.ActorCriticConfig(hidden=(32, 32)))
    trainer = tr.make_train(env, FLAT_CONFIG, small)
    state, records = jax.jit(jax.vmap(trainer))(jax.random.split(jax.random.key(0), 2))
    per_module = np.asarray(records["eval_success"])  # (seeds, epochs, N)
    assert per_module.shape == (2, FLAT_CONFIG.n_epochs, env.num_modules)
    achievable = np.asarray(env.modules.achievable)
    assert np.all(np.isfinite(per_module[..., achievable]))
    assert np.all(np.isnan(per_module[..., ~achievable]))
    assert np.all(np.isfinite(records["critic_loss"]))
    assert state.learner.layout is goal_layouts.FLAT
    width = state.learner.actor["params"]["MLP_0"]["Dense_0"]["kernel"].shape[-2]
    assert width == env.observation_size + 3 * env.num_modules
    assert np.all(np.asarray(state.learner.norm.goal.count) > 0)  # distractor row too
    # the policy reads every module's goal: changing an inactive module's goal changes actions
    learner = jax.tree.map(lambda x: x[0], state.learner)
    obs, goals = jnp.zeros(env.observation_size), jnp.full((env.num_modules, 3), 0.1)
    def act(g):
        return ddpg.policy(learner, small.actor_critic, obs, jnp.int32(0), g)
    assert not np.allclose(act(goals), act(goals.at[2].add(0.1)))
