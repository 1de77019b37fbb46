"""The shared learner (DDPG + M-UVFA + HER) on the cheap pure-JAX stand-in task.

Probe tests check the critic and actor updates against values known in closed form, HER tests
check the relabelling rule against Baselines' convention, and one end-to-end run checks that
the stand-in's Reach module is learned, deterministically, under `jax.vmap` over seeds.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from curious_bench.baselines import agents, ddpg, networks, replay, selectors
from curious_bench.baselines import train as tr
from curious_bench.tasks import modules as mod
from curious_bench.tasks import standin

T = 10  # horizon of synthetic replay episodes
PROBE_HIDDEN = (8, 8, 8)  # wide enough to hand-build probe critics (2 units per action dim)


@pytest.fixture(scope="module")
def env():
    return standin.PointPushStandin()


# ---- stand-in task -------------------------------------------------------------------------

def test_standin_interface_and_reach(env):
    state = env.reset(jax.random.key(0), jnp.int32(0))
    info = state.info
    assert state.obs.shape == (env.observation_size,)
    assert info["goals"].shape == info["outcomes"].shape == (env.num_modules, 3)
    assert info["module"] == 0 and info["gripper"].shape == (3,) and state.reward == -1.0
    step = jax.jit(env.step)
    for _ in range(env.config.episode_length):  # a scripted reach: head straight for the goal
        gap = state.info["goals"][0] - state.info["gripper"]
        state = step(state, jnp.append(jnp.clip(gap / standin.MAX_DISPLACEMENT, -1, 1), 0.0))
    info = state.info
    assert info["truncation"] == 1.0 and state.done == 0.0 and int(info["steps"]) == 50
    assert state.reward == 0.0 and state.metrics["success"] == 1.0
    assert bool(info["moved"][0]) and bool(info["moved"][2])  # gripper moved, distractor walks
    np.testing.assert_array_equal(info["outcomes"][0], info["gripper"])


def test_standin_cube_follows_only_a_touching_point(env):
    state = env.reset(jax.random.key(3), jnp.int32(1))
    cube = state.info["outcomes"][1]
    assert np.allclose(env.step(state, jnp.array([0.0, 0.0, 1.0, 0.0])).info["outcomes"][1], cube)
    start = cube - jnp.array([0.04, 0.0, 0.0])
    near = state.replace(pipeline_state=state.pipeline_state.at[0].set(start))
    arrive = env.step(near, jnp.array([1.0, 0.0, 0.0, 0.0]))  # the arriving step does not push
    np.testing.assert_allclose(arrive.info["outcomes"][1], cube)
    pushed = env.step(arrive, jnp.array([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(pushed.info["outcomes"][1] - cube, [0.05, 0, 0], atol=1e-6)
    assert bool(pushed.info["moved"][1])
    lifted = env.step(pushed, jnp.array([0.0, 0.0, 1.0, 0.0]))
    np.testing.assert_allclose(env.step(lifted, jnp.array([1.0, 0, 0, 0])).info["outcomes"][1],
                               pushed.info["outcomes"][1], atol=1e-6)


# ---- networks and normaliser ---------------------------------------------------------------

def test_policy_input_places_goal_in_active_slots():
    obs, goal = jnp.arange(5.0), jnp.array([7.0, 8.0, 9.0])
    x = networks.policy_input(obs, jnp.int32(2), goal, num_modules=4)
    np.testing.assert_array_equal(x[:5], obs)
    np.testing.assert_array_equal(x[5:9], [0, 0, 1, 0])
    np.testing.assert_array_equal(x[9:], [0] * 6 + [7, 8, 9] + [0] * 3)
    batched = networks.policy_input(jnp.zeros((6, 2, 5)), jnp.zeros((6, 2), jnp.int32),
                                    jnp.ones((6, 2, 3)), 4)
    assert batched.shape == (6, 2, 5 + 4 + 12)


def test_running_norm_matches_numpy_and_keeps_goal_rows_apart():
    rng = np.random.default_rng(0)
    a, b = rng.normal(3.0, 2.0, (100, 4)), rng.normal(-1.0, 0.5, (50, 4))
    norm = networks.norm_update(networks.norm_update(networks.norm_init((4,)), a), b)
    both = np.concatenate([a, b])
    np.testing.assert_allclose(norm.mean, both.mean(0), rtol=1e-5)
    np.testing.assert_allclose(norm.var, both.var(0), rtol=1e-4)
    z = networks.normalize(norm, jnp.asarray(both))
    assert float(jnp.abs(z).max()) <= networks.NORM_CLIP
    tiny = networks.RunningNorm(jnp.zeros(1), jnp.zeros(1), jnp.ones(1))
    assert networks.normalize(tiny, jnp.array([0.01])) == pytest.approx(1.0)  # std floor eps

    inorm = networks.input_norm_init(2, num_modules=3)
    goals = jnp.array([[1.0, 1.0, 1.0], [3.0, 3.0, 3.0], [10.0, 10.0, 10.0]])
    inorm = networks.input_norm_update(inorm, jnp.zeros((3, 2)), jnp.array([0, 0, 2]), goals)
    np.testing.assert_allclose(inorm.goal.mean[:, 0], [2.0, 0.0, 10.0])
    np.testing.assert_allclose(inorm.goal.count[:, 0], [2, 0, 1])


# ---- DDPG probes ---------------------------------------------------------------------------

def _probe_batch(batch=32, obs_size=3, num_modules=2, reward=-1.0, seed=0):
    k = jax.random.split(jax.random.key(seed), 4)
    obs = jax.random.normal(k[0], (batch, obs_size))
    return replay.Transitions(
        obs=obs, action=jax.random.uniform(k[1], (batch, 4), minval=-1, maxval=1),
        next_obs=jax.random.normal(k[2], (batch, obs_size)),
        module=jax.random.randint(k[3], (batch,), 0, num_modules),
        goal=jnp.zeros((batch, 3)), next_goal=jnp.zeros((batch, 3)),
        reward=jnp.full((batch,), reward), episode=jnp.zeros(batch, jnp.int32),
        t=jnp.zeros(batch, jnp.int32), future_t=jnp.ones(batch, jnp.int32),
        relabelled=jnp.zeros(batch, bool))


def _constant_critic(params, value):
    """All kernels zero, output bias = value: Q ≡ value."""
    zeroed = jax.tree.map(jnp.zeros_like, params)
    last = f"Dense_{len(PROBE_HIDDEN)}"
    return jax.tree_util.tree_map_with_path(
        lambda path, x: x + value if last in jax.tree_util.keystr(path)
        and "bias" in jax.tree_util.keystr(path) else x, zeroed)


def _linear_critic(params, w):
    """Q(x, a) = w · a exactly: layer 1 holds relu(a) and relu(-a), layers 2-3 pass them on."""
    p = jax.tree.map(jnp.zeros_like, params)["params"]["MLP_0"]
    a_rows = p["Dense_0"]["kernel"].shape[0] - 4
    k0 = p["Dense_0"]["kernel"]
    for j in range(4):
        k0 = k0.at[a_rows + j, j].set(1.0).at[a_rows + j, 4 + j].set(-1.0)
    p["Dense_0"]["kernel"] = k0
    p["Dense_1"]["kernel"] = p["Dense_2"]["kernel"] = jnp.eye(8)
    p["Dense_3"]["kernel"] = jnp.concatenate([w, -w])[:, None]
    return {"params": {"MLP_0": p}}


def _probe_learner(config, obs_size=3, num_modules=2):
    init = jax.jit(ddpg.init, static_argnums=(1, 2, 3, 4))
    return init(jax.random.key(1), obs_size, num_modules, 4, config)


def test_critic_target_bootstraps_and_clips():
    config = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN)
    learner = _probe_learner(config)
    batch = _probe_batch(reward=-1.0)
    for q_next, expected in [(-10.0, -1.0 - 0.98 * 10.0),  # inside the range: r + γ Q'
                             (-100.0, -50.0),  # below: clipped to -1/(1-γ)
                             (5.0, 0.0)]:  # above: clipped to 0
        probe = learner.replace(target_critic=_constant_critic(learner.critic, q_next))
        target = jax.jit(ddpg.critic_target, static_argnums=1)(probe, config, batch)
        np.testing.assert_allclose(target, expected, rtol=1e-6)


def _updates(config, batch, n):
    """n DDPG updates on one fixed batch, as one jitted loop."""
    return jax.jit(lambda learner: jax.lax.fori_loop(
        0, n, lambda _, state: ddpg.update(state, config, batch)[0], learner))


def test_critic_fits_one_step_target():
    # With Q' ≡ -2 frozen, Q(s, a) -> -1 + 0.98 * -2 everywhere (Adam 1e-3 as the spec).
    config = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN, actor_lr=0.0)
    learner = _probe_learner(config)
    learner = learner.replace(target_critic=_constant_critic(learner.critic, -2.0))
    batch = _probe_batch(reward=-1.0)
    learner = _updates(config, batch, 4000)(learner)
    _, q = ddpg.critic_loss(learner.critic, learner, config, batch)
    np.testing.assert_allclose(q, -2.96, atol=0.05)


def test_critic_value_iteration_reaches_fixed_point():
    # Hard target copies (polyak 0), γ = 0.5, constant reward -1: Q -> -1/(1-γ) = -2. The
    # frozen actor's own actions and s' = s make the bootstrap point a training point, so no
    # extrapolation (or the actor's overestimation) shifts the fixed point.
    config = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN, gamma=0.5, polyak=0.0, actor_lr=0.0,
                             critic_lr=3e-3)
    learner = _probe_learner(config)
    batch = _probe_batch(reward=-1.0)
    batch = batch.replace(next_obs=batch.obs, action=ddpg.policy(
        learner, config, batch.obs, batch.module, batch.goal))
    fit = _updates(config, batch, 300)
    cycle = jax.jit(lambda learner: ddpg.polyak_update(fit(learner), config))
    for _ in range(15):
        learner = cycle(learner)
    _, q = ddpg.critic_loss(learner.critic, learner, config, batch)
    np.testing.assert_allclose(q, -2.0, atol=0.05)


def test_actor_moves_to_argmax_of_probe_critic():
    # With Q = w·a and loss -Q + l2·mean(a²), the optimum is a* = A·w / (2·l2) (A = 4 dims).
    config = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN, critic_lr=0.0, actor_lr=1e-2)
    learner = _probe_learner(config)
    w = jnp.array([0.2, -0.4, 0.1, 0.0])
    learner = learner.replace(critic=_linear_critic(learner.critic, w))
    batch = _probe_batch()
    a_star = 4 * w / (2 * config.action_l2)
    def act(state):
        return ddpg.policy(state, config, batch.obs, batch.module, batch.goal)

    start = float(jnp.abs(act(learner) - a_star).max())
    learner = _updates(config, batch, 400)(learner)
    assert float(jnp.abs(act(learner) - a_star).max()) < min(0.03, start / 5)


def test_polyak_mixes_targets():
    config = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN)
    learner = _probe_learner(config)
    learner = learner.replace(actor=jax.tree.map(jnp.ones_like, learner.actor),
                              target_actor=jax.tree.map(jnp.zeros_like, learner.actor))
    mixed = ddpg.polyak_update(learner, config)
    for leaf in jax.tree.leaves(mixed.target_actor):
        np.testing.assert_allclose(leaf, 0.05, rtol=1e-6)
    shifted = learner.replace(critic=jax.tree.map(lambda x: x + 1.0, learner.critic))
    mixed = ddpg.polyak_update(shifted, config)  # target_critic started equal to critic
    for new, old in zip(jax.tree.leaves(mixed.target_critic), jax.tree.leaves(learner.critic)):
        np.testing.assert_allclose(new, old + 0.05, rtol=1e-5, atol=1e-6)


def test_exploration_noise_and_random_share():
    config = ddpg.ActorCriticConfig()
    action = jnp.zeros((40_000, 4))
    noisy = ddpg.explore(jax.random.key(0), action, config)
    assert float(jnp.abs(noisy).max()) <= 1.0
    # A uniform action is |a| > 0.8 w.p. 0.2 per dim; σ = 0.2 noise is, w.p. 6e-5.
    wide = jnp.any(jnp.abs(noisy) > 0.8, axis=-1).mean()
    assert abs(float(wide) - 0.3 * (1 - 0.8 ** 4)) < 0.01
    small = noisy[jnp.all(jnp.abs(noisy) < 0.8, axis=-1)]
    assert 0.18 < float(jnp.std(small)) < 0.3  # mostly the σ = 0.2 part


# ---- replay and HER ------------------------------------------------------------------------

def _labelled_episodes(n_episodes, num_modules=3, horizon=T, module=None):
    """outcomes[e, t, n] = (e, t, n) and goals[e, t, n] = (-1 - e, -1 - t, n), so a sampled goal
    names where it came from."""
    e, t, n = np.meshgrid(np.arange(n_episodes), np.arange(horizon + 1), np.arange(num_modules),
                          indexing="ij")
    outcomes = np.stack([e, t, n], -1).astype(np.float32)
    goals = np.stack([-1 - e, -1 - t, n], -1).astype(np.float32)
    obs = np.broadcast_to(np.arange(horizon + 1, dtype=np.float32)[None, :, None],
                          (n_episodes, horizon + 1, 2))
    mods = np.arange(n_episodes) % num_modules if module is None else np.full(n_episodes, module)
    return replay.Episodes(
        obs=jnp.asarray(obs + 100 * np.arange(n_episodes)[:, None, None]),
        actions=jnp.zeros((n_episodes, horizon, 4)), outcomes=jnp.asarray(outcomes),
        gripper=jnp.zeros((n_episodes, horizon + 1, 3)), goals=jnp.asarray(goals),
        module=jnp.asarray(mods, jnp.int32),
        moved=jnp.asarray(np.eye(num_modules, dtype=bool)[mods]))


def _filled_buffer(n_episodes=6, capacity=8):
    buffer = replay.init(capacity, T, 2, 3)
    return replay.add(buffer, _labelled_episodes(n_episodes))


def _reward_fn():
    arrays = mod.module_arrays(standin.DEFAULT_MODULES, n_cubes=1)
    return lambda *args: mod.compute_reward(arrays, *args)


def _sample(buffer, n, **kw):
    fn = jax.jit(lambda b, k: replay.sample(b, k, n, _reward_fn(), **kw))
    return jax.tree.map(np.asarray, fn(buffer, jax.random.key(7)))


def test_circular_add_overwrites_oldest():
    buffer = replay.init(5, T, 2, 3)
    buffer = replay.add(buffer, _labelled_episodes(3))
    assert int(buffer.size) == 3 and int(buffer.insert_at) == 3
    later = _labelled_episodes(3)
    later = later.replace(obs=later.obs + 1000)
    buffer = replay.add(buffer, later)
    assert int(buffer.size) == 5 and int(buffer.insert_at) == 1
    np.testing.assert_array_equal(buffer.episodes.obs[:, 0, 0], [1200, 100, 200, 1000, 1100])


def test_her_goals_come_from_later_steps_of_the_same_episode():
    buffer = _filled_buffer()
    s = _sample(buffer, 20_000)
    assert set(np.unique(s.episode)) == set(range(6))  # only stored slots, all of them
    assert s.t.min() == 0 and s.t.max() == T - 1
    np.testing.assert_array_equal(s.obs[:, 0], 100 * s.episode + s.t)
    np.testing.assert_array_equal(s.next_obs[:, 0], 100 * s.episode + s.t + 1)
    np.testing.assert_array_equal(s.module, np.arange(6)[s.episode] % 3)  # episode's own module
    r = s.relabelled
    np.testing.assert_array_equal(s.goal[r], np.stack([s.episode, s.future_t, s.module], -1)[r])
    np.testing.assert_array_equal(s.goal[r], s.next_goal[r])
    assert np.all(s.future_t[r] >= s.t[r] + 1) and np.all(s.future_t[r] <= T)
    original = np.stack([-1 - s.episode, -1 - s.t, s.module], -1)
    np.testing.assert_array_equal(s.goal[~r], original[~r])
    np.testing.assert_array_equal(s.next_goal[~r][:, 1], -2 - s.t[~r])
    # t' is uniform on [t+1, T], both ends included (Baselines' convention).
    at0 = r & (s.t == 0)
    assert set(np.unique(s.future_t[at0])) == set(range(1, T + 1))
    assert abs(s.future_t[at0].mean() - (T + 1) / 2) < 0.3
    assert np.all(s.future_t[r & (s.t == T - 1)] == T)


def test_her_relabelled_share_and_rewards():
    buffer = _filled_buffer()
    s = _sample(buffer, 20_000)
    assert abs(s.relabelled.mean() - 0.8) < 0.015  # 5σ for n = 20 000
    # Labelled outcomes are >= 1 apart, so success happens iff the goal is outcome t+1 itself.
    hit = s.relabelled & (s.future_t == s.t + 1)
    np.testing.assert_array_equal(s.reward, np.where(hit, 0.0, -1.0))
    assert abs(s.reward.mean() + 1 - 0.8 * np.mean(1.0 / (T - np.arange(T)))) < 0.02
    assert _sample(buffer, 5000, relabel_p=0.0).relabelled.sum() == 0


def test_her_rewards_match_compute_reward_on_real_rollouts(env):
    probe = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN)
    learner = _probe_learner(probe, env.observation_size, env.num_modules)
    modules = jnp.arange(16) % env.num_modules
    horizon = env.config.episode_length

    @jax.jit
    def collect_and_sample(key):
        collect_key, sample_key = jax.random.split(key)
        episodes, success = tr.rollouts(env, learner, ddpg.DDPG().build(probe), collect_key,
                                        modules, noisy=True)
        buffer = replay.add(replay.init(16, horizon, env.observation_size, env.num_modules),
                            episodes)
        s = replay.sample(buffer, sample_key, 4096, env.compute_reward)
        e, t, m = s.episode, s.t, s.module
        expected, _ = env.compute_reward(m, episodes.outcomes[e, t + 1, m], s.next_goal,
                                         episodes.gripper[e, t + 1])
        last = jnp.arange(16)
        final, _ = env.compute_reward(modules, episodes.outcomes[last, -1, modules],
                                      episodes.goals[last, -1, modules], episodes.gripper[:, -1])
        return episodes, success, s, expected, final

    episodes, success, s, expected, final = collect_and_sample(jax.random.key(1))
    assert episodes.obs.shape == (16, horizon + 1, env.observation_size)
    np.testing.assert_array_equal(episodes.module, modules)
    np.testing.assert_array_equal(s.reward, expected)
    assert 0.05 < float((s.reward == 0).mean()) < 0.95  # both outcomes occur
    # The final-step success a rollout reports is the env's own reward at step T.
    np.testing.assert_array_equal(success, final + 1.0)


def test_training_module_substitutes_descriptor_and_goal():
    buffer = _filled_buffer()
    s = _sample(buffer, 4000, train_module=jnp.full((4000,), 2, jnp.int32))
    assert np.all(s.module == 2)
    np.testing.assert_array_equal(s.goal[:, 2], 2.0)  # module 2's outcome or module 2's goal
    r = s.relabelled
    np.testing.assert_array_equal(s.goal[r][:, 0], s.episode[r])


def test_episode_weights_restrict_sampling_to_moved_episodes():
    buffer = _filled_buffer(n_episodes=6, capacity=8)  # slots 6, 7 empty
    weights = replay.moved_weights(buffer)  # module i moved in episodes e with e % 3 == i
    assert weights.shape == (3, 8) and float(weights[:, 6:].sum()) == 0
    row = jnp.arange(3000) % 3
    s = _sample(buffer, 3000, episode_weights=weights, weight_row=row,
                train_module=row.astype(jnp.int32))
    np.testing.assert_array_equal(s.episode % 3, np.asarray(row))
    for i in range(3):
        assert set(np.unique(s.episode[np.asarray(row) == i])) == {i, i + 3}
    # A row without weight on any stored episode falls back to uniform over stored ones.
    empty = jnp.zeros((1, 8)).at[0, 7].set(1.0)
    s = _sample(buffer, 3000, episode_weights=empty)
    assert set(np.unique(s.episode)) == set(range(6))


@pytest.mark.parametrize("capacity", [1, 2, 7, 64, 1000])
def test_search_rows_is_searchsorted_right_on_each_row(capacity):
    rng = np.random.default_rng(capacity)
    steps = rng.integers(0, 3, (4, capacity)).astype(np.float32)  # ties where a step is 0
    cdf = np.cumsum(steps, -1)
    row = rng.integers(0, 4, 500)
    # Exact cdf values (ties), values between them, below the first and beyond the last
    x = np.concatenate([cdf[row[:200], rng.integers(0, capacity, 200)],
                        rng.uniform(-1, cdf[row[200:], -1] + 1)]).astype(np.float32)
    got = jax.jit(replay.search_rows)(jnp.asarray(cdf), jnp.asarray(row), jnp.asarray(x))
    expected = [np.searchsorted(cdf[r], v, side="right") for r, v in zip(row, x)]
    np.testing.assert_array_equal(np.asarray(got), expected)


def test_weighted_episode_draws_follow_the_weights_and_an_empty_row_falls_back():
    from scipy import stats as sps

    buffer = _filled_buffer(n_episodes=6, capacity=8)  # slots 6, 7 empty
    weights = jnp.asarray([[1.0, 2.0, 0.0, 3.0, 4.0, 0.0, 5.0, 5.0],  # 6, 7 are not stored
                           [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 9.0, 0.0]])  # none stored: uniform
    n = 30_000
    row = jnp.arange(n) % 2
    s = _sample(buffer, n, episode_weights=weights, weight_row=row)
    for r, expected in ((0, np.asarray([1.0, 2, 0, 3, 4, 0])), (1, np.ones(6))):
        counts = np.bincount(s.episode[np.asarray(row) == r], minlength=8)
        assert counts[6:].sum() == 0 and counts[:6][expected == 0].sum() == 0, counts
        p = expected[expected > 0] / expected.sum()
        observed = counts[:6][expected > 0]
        assert sps.chisquare(observed, observed.sum() * p).pvalue > 1e-3, (r, counts)


# ---- selectors and the whole program -------------------------------------------------------

def test_uniform_selector():
    uniform = selectors.uniform()
    state = uniform.init(4)
    np.testing.assert_allclose(uniform.probs(state), 0.25)
    state = uniform.update(state, jnp.array([0, 1]), jnp.array([1.0, 0.0]))
    draws = selectors.select(uniform, state, jax.random.key(0), 8000)
    np.testing.assert_allclose(np.bincount(draws, minlength=4) / 8000, 0.25, atol=0.02)


@pytest.mark.parametrize("change, message", [
    (dict(her_k=-1), r"her_k must be >= 0, got -1"),
    (dict(batch_size=0), r"batch_size must be >= 1, got 0"),
    (dict(n_envs=4, buffer_episodes=3), r"buffer_episodes \(3\) must hold"),
])
def test_bad_budgets_are_clear_value_errors(change, message):
    with pytest.raises(ValueError, match=message):
        tr.TrainConfig(**change)


def test_her_k_zero_is_a_valid_budget_without_relabelling():
    assert replay.future_p(tr.TrainConfig(her_k=0).her_k) == 0.0


def test_eval_modules_cover_achievable_evenly(env):
    np.testing.assert_array_equal(tr.eval_modules(env, 5), [0, 1, 0, 1, 0])


def test_evaluate_reports_achievable_modules_only(env):
    config = tr.TrainConfig(n_eval=6)
    agent = agents.Agent("probe", "probe-sized networks",
                         actor_critic=ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN))
    learner = _probe_learner(agent.actor_critic, env.observation_size, env.num_modules)
    ops = agent.learner_ops()
    records = jax.jit(lambda k: tr.evaluate(env, learner, config, ops, k))(jax.random.key(0))
    per_module = np.asarray(records["eval_success"])
    assert np.all(np.isfinite(per_module[:2])) and np.isnan(per_module[2])  # distractor skipped
    assert float(records["eval_success_mean"]) == pytest.approx(per_module[:2].mean())


REACH_ENV = standin.PointPushStandin(standin.StandinConfig(
    modules=(mod.Module(mod.Kind.REACH),), episode_length=25))
LEARN_CONFIG = tr.TrainConfig(n_envs=2, n_epochs=15, cycles_per_epoch=5, n_updates=20,
                              batch_size=64, buffer_episodes=100, n_eval=20)


def _two_seed_run():
    train = jax.jit(jax.vmap(tr.make_train(REACH_ENV, LEARN_CONFIG)))
    return jax.block_until_ready(train(jax.random.split(jax.random.key(42), 2)))


@pytest.fixture(scope="module")
def two_seed_run():
    return _two_seed_run()


@pytest.mark.slow
def test_reach_is_learned_under_vmap_over_seeds(two_seed_run):
    # Full-size networks and the spec's hyperparameters; only the budget (and batch) is small.
    state, records = two_seed_run
    success = np.asarray(records["eval_success_mean"])  # (seeds, epochs)
    assert success.shape == (2, LEARN_CONFIG.n_epochs)
    assert np.all(success[:, 0] <= 0.3), success
    assert np.all(success[:, -3:].mean(1) >= 0.9), success  # typically >= 0.9 from epoch ~9
    np.testing.assert_array_equal(records["env_steps"][0, -1], 15 * 5 * 2 * 25)
    assert int(state.buffer.size[0]) == LEARN_CONFIG.buffer_episodes  # the buffer wrapped
    goals = np.asarray(state.buffer.episodes.goals[0, :, 0, 0])  # every episode got a new goal
    assert np.unique(goals, axis=0).shape[0] == LEARN_CONFIG.buffer_episodes
    kernels = state.learner.actor["params"]["MLP_0"]["Dense_0"]["kernel"]
    assert not np.array_equal(kernels[0], kernels[1])  # the two seeds differ


@pytest.mark.slow
def test_same_seed_is_bitwise_identical(two_seed_run):
    # A fresh make_train and trace (compiled code comes from the persistent cache): catches
    # Python-side state leaking between builds as well as run-to-run nondeterminism.
    first, second = two_seed_run, _two_seed_run()
    same = jax.tree.map(lambda a, b: np.array_equal(_bits(a), _bits(b), equal_nan=True),
                        first, second)
    assert all(jax.tree.leaves(same))


def _bits(x):
    is_key = jnp.issubdtype(x.dtype, jax.dtypes.prng_key)
    return np.asarray(jax.random.key_data(x) if is_key else x)
