"""CURIOUS's modular parts on the stand-in task: the learning-progress selector against a numpy
reference (queues, windows, the eps mixture, the uniform fallback, masks), the interest-replay
minibatch split, self-evaluation rollouts, and every registered agent end to end under
jit(vmap) with its developmental records."""

import collections
import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from curious_bench.baselines import agents, ddpg, example_competence, replay
from curious_bench.baselines import selectors as sel
from curious_bench.baselines import train as tr
from curious_bench.tasks import standin

SMALL = ddpg.ActorCriticConfig(hidden=(16, 16))  # end-to-end plumbing tests need no real learning
SMALL_OPS = ddpg.DDPG().build(SMALL)


@pytest.fixture(scope="module")
def env():
    return standin.PointPushStandin(standin.StandinConfig(episode_length=10))


# ---- learning-progress selector against a numpy reference ----------------------------------

def _reference(queue: collections.deque, window: int) -> tuple[float, float]:
    """SPEC section 2, literally: w = min(size // 2, l) on the newest 2l results."""
    q = list(queue)
    w = min(len(q) // 2, window)
    if w == 0:
        return 0.0, 0.0
    newest, before = np.mean(q[-w:]), np.mean(q[-2 * w:-w])
    return newest, abs(newest - before)


def test_queues_match_reference_through_wraps_windows_and_masks():
    window, n_modules = 4, 3
    selector = sel.learning_progress(window, eps=0.4)
    update = jax.jit(selector.update)
    state = selector.init(n_modules)
    refs = [collections.deque(maxlen=2 * window) for _ in range(n_modules)]
    rng = np.random.default_rng(0)
    sizes_seen = set()
    for _ in range(40):  # ~40 * 5 * 0.7 / 3 ≈ 47 results per module: wraps 2l = 8 many times
        module = rng.integers(0, n_modules, 5)
        success = rng.integers(0, 2, 5).astype(np.float32)
        mask = rng.random(5) < 0.7
        state = update(state, jnp.asarray(module), jnp.asarray(success), jnp.asarray(mask))
        for m, s, keep in zip(module, success, mask):
            if keep:
                refs[m].append(s)
        diag = selector.diagnostics(state)
        for m in range(n_modules):
            sizes_seen.add(len(refs[m]))
            c, lp = _reference(refs[m], window)
            assert float(diag["competence"][m]) == pytest.approx(c, abs=1e-6)
            assert float(diag["lp"][m]) == pytest.approx(lp, abs=1e-6)
    assert sizes_seen >= set(range(2 * window + 1))  # every window size 0..l was exercised
    assert int(state.queues.count.sum()) > 3 * 2 * window  # and the queues wrapped


def test_queue_wraps_at_two_windows_keeping_the_newest():
    selector = sel.learning_progress(window=3)
    state = selector.update(selector.init(1), jnp.zeros(8, jnp.int32), jnp.arange(8.0))
    assert int(state.queues.count[0]) == 8 and state.queues.results.shape == (1, 6)
    kept = sorted(np.asarray(state.queues.results[0]).tolist())
    assert kept == [2, 3, 4, 5, 6, 7]  # 0, 1 dropped
    diag = selector.diagnostics(state)  # newest 3: 5 6 7, the 3 before: 2 3 4
    assert float(diag["competence"][0]) == pytest.approx(6.0)
    assert float(diag["lp"][0]) == pytest.approx(3.0)


def test_window_is_half_the_queue_until_full():
    selector = sel.learning_progress(window=300)
    state = selector.update(selector.init(1), jnp.zeros(5, jnp.int32),
                            jnp.array([0.0, 0.0, 1.0, 1.0, 1.0]))
    # size 5 -> w = 2: newest (1, 1), before (0, 1)
    diag = selector.diagnostics(state)
    assert float(diag["competence"][0]) == pytest.approx(1.0)
    assert float(diag["lp"][0]) == pytest.approx(0.5)


def _queues_with_lp(window=2):
    """Module LPs 1, 0, 0.5 (w = 2): (0 0 1 1), (1 1 1 1), (0 1 1 1)."""
    results = {0: [0, 0, 1, 1], 1: [1, 1, 1, 1], 2: [0, 1, 1, 1]}
    module = jnp.array([m for m, r in results.items() for _ in r])
    success = jnp.array([s for r in results.values() for s in r], jnp.float32)
    return module, success


def test_lp_probs_are_the_eps_mixture():
    selector = sel.learning_progress(window=2, eps=0.4)
    state = selector.update(selector.init(3), *_queues_with_lp())
    np.testing.assert_allclose(selector.diagnostics(state)["lp"], [1.0, 0.0, 0.5])
    expected = 0.4 / 3 + 0.6 * np.array([1.0, 0.0, 0.5]) / 1.5
    np.testing.assert_allclose(selector.probs(state), expected, rtol=1e-6)
    assert float(selector.probs(state).sum()) == pytest.approx(1.0)


def test_lp_probs_uniform_while_every_lp_is_zero():
    selector = sel.learning_progress(window=2, eps=0.4)
    np.testing.assert_allclose(selector.probs(selector.init(4)), 0.25)
    constant = selector.update(selector.init(4), jnp.array([0, 0, 0, 0, 1, 1]), jnp.ones(6))
    assert float(selector.diagnostics(constant)["competence"][0]) == 1.0  # competent, no LP
    np.testing.assert_allclose(selector.probs(constant), 0.25)


def test_masked_out_results_are_ignored():
    selector = sel.learning_progress(window=2)
    state = selector.update(selector.init(3), *_queues_with_lp())
    module, success = jnp.array([0, 1, 2, 2]), jnp.array([1.0, 0.0, 0.0, 1.0])
    same = selector.update(state, module, success, jnp.zeros(4, bool))
    assert all(jax.tree.leaves(jax.tree.map(np.array_equal, state, same)))
    one = selector.update(state, module, success, jnp.array([False, True, False, False]))
    np.testing.assert_array_equal(one.queues.count - state.queues.count, [0, 1, 0])


def test_uniform_tracks_competence_but_selects_uniformly():
    lp, uniform = sel.learning_progress(window=2), sel.uniform(window=2)
    lp_state = lp.update(lp.init(3), *_queues_with_lp())
    uniform_state = uniform.update(uniform.init(3), *_queues_with_lp())
    np.testing.assert_allclose(uniform.probs(uniform_state), 1 / 3)
    for key in ("competence", "lp"):
        np.testing.assert_array_equal(uniform.diagnostics(uniform_state)[key],
                                      lp.diagnostics(lp_state)[key])


def test_inverse_competence_example_selector():
    selector = example_competence.InverseCompetence(window=2, eps=0.4).build()
    state = selector.update(selector.init(3), *_queues_with_lp())  # competence 1, 1, 1
    np.testing.assert_allclose(selector.probs(state), 1 / 3)  # fully competent: uniform
    state = selector.update(state, jnp.array([1, 1]), jnp.array([0.0, 0.0]))  # C = 1, 0, 1
    np.testing.assert_allclose(selector.probs(state), [0.4 / 3, 0.4 / 3 + 0.6, 0.4 / 3],
                               rtol=1e-6)


def _old_mixture(scores, eps):
    """The eps mixture as it was written with eps a constant of the program (before the
    weights became data): the reference the shared program must match bit for bit."""
    n = scores.shape[-1]
    total = scores.sum(-1, keepdims=True)
    mixed = eps / n + (1.0 - eps) * scores / jnp.where(total > 0, total, 1.0)
    return jnp.where(total > 0, mixed, 1.0 / n)


@pytest.mark.parametrize("n", [1, 3, 4, 5, 16])
def test_weights_as_data_give_the_constant_formulas_bits(n):
    """The three built-in selectors are one score mixture whose weights are data; compiled as
    the training program runs them, vmapped over seeds, each gives bitwise the probabilities of
    its own formula with eps a constant. (Unbatched, XLA evaluated both alike even for a
    version whose vmapped floats differed by 1 ulp; the vmapped check catches that version.)"""
    rng = np.random.default_rng(n)
    seeds = 5
    references = {  # selector -> its formula over (competence, |LP|), as a compiled constant
        sel.learning_progress(window=4, eps=0.4): lambda c, lp: _old_mixture(lp, 0.4),
        example_competence.inverse_competence(window=4, eps=0.4):
            lambda c, lp: _old_mixture(1.0 - c, 0.4),
        sel.uniform(window=4): lambda c, lp: jnp.full((n,), 1.0 / n),
    }
    for selector, formula in references.items():
        state = jax.vmap(lambda _: selector.init(n))(jnp.arange(seeds))
        update = jax.jit(jax.vmap(selector.update))
        probs = jax.jit(jax.vmap(selector.probs))
        reference = jax.jit(jax.vmap(lambda q, f=formula: f(*sel.competence_and_lp(q))))
        for _ in range(12):  # through zero LP, partial windows and full ones
            module = jnp.asarray(rng.integers(0, n, (seeds, 7)))
            success = jnp.asarray(rng.random((seeds, 7)) < rng.random((seeds, 1)), jnp.float32)
            state = update(state, module, success, jnp.asarray(rng.random((seeds, 7)) < 0.8))
            got, want = np.asarray(probs(state)), np.asarray(reference(state.queues))
            np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    assert len({sel.program_functions(s) for s in references}) == 1  # one program for all


def test_selector_configs_reject_bad_values():
    with pytest.raises(ValueError, match="window"):
        sel.LearningProgress(window=0)
    with pytest.raises(ValueError, match="eps"):
        sel.LearningProgress(eps=1.5)
    with pytest.raises(ValueError, match="InverseCompetence"):
        example_competence.InverseCompetence(eps=-0.1)


# ---- interest-replay minibatch split -------------------------------------------------------

@pytest.mark.parametrize("probs, n, counts", [
    ([0.5, 0.3, 0.2], 7, [4, 2, 1]),  # floors 3 2 1, leftover 1 -> largest remainder (0.5)
    ([0.1, 0.2, 0.7], 10, [1, 2, 7]),  # exact: no leftover
    ([1 / 3, 1 / 3, 1 / 3], 4, [2, 1, 1]),  # tie on remainders: lower id first
    ([0.05, 0.05, 0.9], 8, [1, 0, 7]),  # floors 0 0 7, remainders .4 .4 .2: tie -> module 0
])
def test_minibatch_split_known_answer(probs, n, counts):
    ids = np.asarray(sel.minibatch_split(jnp.asarray(probs), n))
    assert ids.shape == (n,) and np.all(np.diff(ids) >= 0)
    np.testing.assert_array_equal(np.bincount(ids, minlength=len(probs)), counts)


def test_minibatch_split_of_eps_mixture_sums_to_n():
    probs = sel.eps_mixture(jnp.array([0.3, 0.0, 0.0, 0.7, 0.1]), 0.4)
    ids = np.asarray(jax.jit(sel.minibatch_split, static_argnums=1)(probs, 256))
    counts = np.bincount(ids, minlength=5)
    assert counts.sum() == 256
    assert np.all(np.abs(counts - 256 * np.asarray(probs)) < 1.0)  # within one slot of n p
    with pytest.raises(ValueError, match="minibatch size"):
        sel.minibatch_split(probs, 0)


def test_interest_replay_samples_each_module_from_its_moved_episodes(env):
    learner = ddpg.init(jax.random.key(0), env.observation_size, env.num_modules,
                        env.action_size, SMALL)
    episodes, _ = tr.rollouts(env, learner, SMALL_OPS, jax.random.key(1),
                              jnp.array([0, 0, 1, 1, 2, 2]), noisy=True)
    buffer = replay.add(replay.init(8, 10, env.observation_size, env.num_modules), episodes)
    moved = np.asarray(buffer.episodes.moved[:6])
    assert moved[:, 0].all() and moved[:, 2].all()  # the gripper and the distractor always move
    probs = jnp.array([0.5, 0.25, 0.25])
    kwargs = tr.interest_sampler(probs, 64)
    batch = replay.sample(buffer, jax.random.key(2), 64, env.compute_reward,
                          episode_weights=replay.moved_weights(buffer), **kwargs)
    module, episode = np.asarray(batch.module), np.asarray(batch.episode)
    np.testing.assert_array_equal(np.bincount(module, minlength=3), [32, 16, 16])
    assert np.all(episode < 6)
    if moved[:, 1].any():  # Push's buffer is non-empty: its samples come from it only
        assert np.all(moved[episode, module])
    else:  # empty: its slots fall back to all stored episodes, still trained as Push
        assert np.all(moved[episode[module != 1], module[module != 1]])
    reward, _ = env.compute_reward(batch.module, buffer.episodes.outcomes[
        batch.episode, batch.t + 1, batch.module], batch.next_goal, buffer.episodes.gripper[
        batch.episode, batch.t + 1])
    np.testing.assert_array_equal(batch.reward, reward)  # recomputed for the substituted module


# ---- self-evaluation -----------------------------------------------------------------------

def test_self_eval_share_and_uniform_modules():
    selector = sel.learning_progress(window=2, eps=0.0)
    state = selector.update(selector.init(3), jnp.array([0, 0, 0, 0]),
                            jnp.array([0.0, 0.0, 1.0, 1.0]))  # LP only on module 0
    modules, self_eval = jax.jit(tr.plan_rollouts, static_argnums=(0, 3, 4, 5))(
        selector, state, jax.random.key(0), 20_000, 0.1, 3)
    modules, self_eval = np.asarray(modules), np.asarray(self_eval)
    assert abs(self_eval.mean() - 0.1) < 0.01  # 5 sigma at n = 20 000
    assert np.all(modules[~self_eval] == 0)  # exploration follows the selector
    np.testing.assert_allclose(np.bincount(modules[self_eval], minlength=3) / self_eval.sum(),
                               1 / 3, atol=0.04)  # self-evaluation is uniform over modules


def test_self_eval_rollouts_are_noise_free(env):
    learner = ddpg.init(jax.random.key(0), env.observation_size, env.num_modules,
                        env.action_size, SMALL)
    modules, key = jnp.array([0, 1, 2, 0]), jax.random.key(3)
    noisy = jnp.array([True, False, True, False])
    run = jax.jit(
        lambda flags: tr.rollouts(env, learner, SMALL_OPS, key, modules, flags)[0].actions)
    mixed = np.asarray(run(noisy))  # one program for all three: bitwise comparable
    clean, explored = np.asarray(run(jnp.zeros(4, bool))), np.asarray(run(jnp.ones(4, bool)))
    np.testing.assert_array_equal(mixed[~np.asarray(noisy)], clean[[1, 3]])
    np.testing.assert_array_equal(mixed[np.asarray(noisy)], explored[[0, 2]])
    assert not np.allclose(clean[0], explored[0])
    static_clean = tr.rollouts(env, learner, SMALL_OPS, key, modules, noisy=False)[0].actions
    np.testing.assert_allclose(clean, static_clean, atol=1e-5)  # as the external evaluation


# ---- every registered agent end to end -----------------------------------------------------

E2E = tr.TrainConfig(n_envs=8, n_epochs=2, cycles_per_epoch=2, n_updates=2, batch_size=16,
                     buffer_episodes=64, n_eval=4)
SEEDS = 2
# One compiled init and run per program identity, shared as the runner shares them: curious,
# muvfa-random and inverse-competence differ only in data (their selectors' states).
_E2E_PROGRAMS: dict = {}


def _end_to_end(env, agent):
    trainer = tr.make_train(env, E2E, agent)
    identity = trainer.program_identity()
    if identity not in _E2E_PROGRAMS:
        _E2E_PROGRAMS[identity] = (jax.jit(jax.vmap(trainer.init_with, in_axes=(0, None))),
                                   jax.jit(jax.vmap(lambda s: trainer.run(s, E2E.n_epochs))))
    init, run = _E2E_PROGRAMS[identity]
    keys = jax.random.split(jax.random.key(0), SEEDS)
    return run(init(keys, trainer.selector.init(env.num_modules)))


@pytest.mark.parametrize("name", agents.list_agents())
def test_registered_agent_runs_end_to_end(env, name):
    agent = dataclasses.replace(agents.get(name), actor_critic=SMALL)
    state, records = _end_to_end(env, agent)
    n = env.num_modules
    for key in ("competence", "lp", "selector_probs", "eval_success"):
        assert records[key].shape == (SEEDS, E2E.n_epochs, n), key
    for key in ("competence", "lp", "selector_probs", "train_success", "self_eval_share",
                "critic_loss", "actor_loss"):
        assert np.all(np.isfinite(records[key])), key
    achievable = np.asarray(env.modules.achievable)
    assert np.all(np.isfinite(records["eval_success"][..., achievable]))  # per-module success
    assert np.all(np.isnan(records["eval_success"][..., ~achievable]))  # distractor: not scored
    np.testing.assert_allclose(records["selector_probs"].sum(-1), 1.0, rtol=1e-5)
    # Self-evaluation episodes are stored and only they feed competence:
    episodes = E2E.n_epochs * E2E.cycles_per_epoch * E2E.n_envs
    assert np.all(np.asarray(state.buffer.size) == min(episodes, E2E.buffer_episodes))
    self_evals = np.asarray(records["self_eval_share"]).sum(1) * E2E.cycles_per_epoch * E2E.n_envs
    counts = np.asarray(state.selector.queues.count)
    np.testing.assert_allclose(counts.sum(-1), self_evals, atol=1e-4)
    if agent.self_eval_p == 0:
        assert np.all(counts == 0)


# ---- developmental behaviour on Reach / Push / Distract -------------------------------------

# Enough seeds that the properties below are stated over seeds, with margins that another
# CPU's float rounding cannot cross: a fixed seed's trajectory shifts by an epoch or so between
# CPU kinds (AVX-512 or not; `XLA_FLAGS=--xla_cpu_max_isa=AVX` shows it on any x86-64 machine),
# so no assertion names an exact epoch of one seed.
DEVELOPMENTAL_SEEDS = 8


def _developmental(perturbation=None, n_epochs=20):
    env = standin.PointPushStandin(standin.StandinConfig(episode_length=25))
    config = tr.TrainConfig(n_envs=16, n_epochs=n_epochs, cycles_per_epoch=5, n_updates=20,
                            batch_size=64, buffer_episodes=400, n_eval=8)
    agent = dataclasses.replace(agents.get("curious"), selector=sel.LearningProgress(window=10))
    _, records = jax.jit(jax.vmap(tr.make_train(env, config, agent, perturbation)))(
        jax.random.split(jax.random.key(0), DEVELOPMENTAL_SEEDS))
    return jax.device_get(records)


@functools.cache
def developmental_run():
    """A short CURIOUS run on the stand-in (8 seeds, 20 epochs, l = 10), shared by the
    developmental and the perturbation tests."""
    return _developmental()


def _window_means(x, starts, width=4):
    """Per seed, the mean of x[seed, start:start + width] (x: seeds x epochs)."""
    return np.array([x[s, t:t + width].mean() for s, t in enumerate(starts)])


@pytest.mark.slow
def test_curious_ignores_the_distractor_and_reach_lp_rises():
    """A short CURIOUS run (8 seeds; the window scaled to the budget, l = 10). Exactly, on any
    CPU: the distractor's LP is 0 throughout and its probability eps/N whenever any LP is
    positive. Over seeds, with margins: in the 4 epochs from the one where Reach's competence
    first exceeds 0.3, Reach's LP is at least twice Push's on average, larger in at least 6 of
    the 8 seeds, and its selection probability is at least 0.2 above Push's on average (the
    selector follows the LP of the module being learned); by the end Reach is learned and its
    competence has caught up."""
    records = developmental_run()
    lp, probs = np.asarray(records["lp"]), np.asarray(records["selector_probs"])
    reach, push, distract = 0, 1, 2
    assert np.all(lp[..., distract] == 0.0)
    any_lp = lp.sum(-1) > 0
    assert any_lp.mean() > 0.5
    np.testing.assert_allclose(probs[..., distract][any_lp], 0.4 / 3, rtol=1e-5)
    np.testing.assert_allclose(probs[..., distract][~any_lp], 1 / 3, rtol=1e-5)
    competence = np.asarray(records["competence"])[..., reach]
    assert np.all((competence > 0.3).any(1)), competence
    starts = np.argmax(competence > 0.3, axis=1)
    assert np.all(starts + 4 <= competence.shape[1]), ("Reach was learned too late", starts)
    lp_reach, lp_push = (_window_means(lp[..., m], starts) for m in (reach, push))
    assert lp_reach.mean() >= 2 * lp_push.mean(), (lp_reach, lp_push)
    assert (lp_reach > lp_push).sum() >= 6, (lp_reach, lp_push)
    p_reach, p_push = (_window_means(probs[..., m], starts) for m in (reach, push))
    assert p_reach.mean() >= p_push.mean() + 0.2, (p_reach, p_push)
    late = records["eval_success"][:, -5:, reach].mean(1)
    assert late.mean() >= 0.9 and np.all(late >= 0.5), late
    assert competence[:, -1].mean() >= 0.8, competence[:, -1]


def test_flat_layout_refuses_interest_replay():
    with pytest.raises(ValueError, match="interest_replay needs the modular goal layout"):
        dataclasses.replace(agents.get("her-flat"), name="flat-interest", interest_replay=True)
    dataclasses.replace(agents.get("curious"), name="modular-interest")  # modular: fine


@pytest.mark.slow
def test_sensor_perturbation_takes_effect_at_its_epoch_and_lp_reacts():
    """Finding 5 on the stand-in (8 seeds): after 14 epochs, when Reach is learned, the agent
    perceives its own position 14 cm off. Exactly: everything before is bitwise the
    unperturbed run (the same process), and from the 15th epoch Reach fails every evaluation
    (14 cm is nearly 3 success radii). Over seeds, with margins: Reach's eval success averages
    at least 0.8 over the 3 epochs before the fault and in the first epoch after it when
    unperturbed; within 4 epochs its competence falls at least 0.5 below the unperturbed run's
    on average (0.3 in every seed); its LP (|change| of competence, so a fall counts) is
    positive in at least 3/4 of those seed-epochs and at least 0.2 above the unperturbed run's
    on average."""
    after = 14
    clean = developmental_run()
    # the perturbed run ends with the 4 epochs after the fault that the assertions read
    hit = _developmental(tr.SensorPerturbation("reach", after, (0.1, 0.1, 0.0)), after + 4)
    reach = 0
    for key in ("eval_success", "lp", "competence", "selector_probs", "critic_loss"):
        np.testing.assert_array_equal(hit[key][:, :after], clean[key][:, :after], err_msg=key)
    assert clean["eval_success"][:, after - 3:after, reach].mean() >= 0.8  # learned by then
    assert np.all(hit["eval_success"][:, after, reach] == 0.0)  # fails from that very epoch
    assert clean["eval_success"][:, after, reach].mean() >= 0.8
    window = slice(after, after + 4)
    fall = (clean["competence"][:, window, reach] - hit["competence"][:, window, reach]).max(1)
    assert fall.mean() >= 0.5 and np.all(fall >= 0.3), fall
    lp_hit, lp_clean = hit["lp"][:, window, reach], clean["lp"][:, window, reach]
    assert (lp_hit > 0).mean() >= 0.75, lp_hit
    assert lp_hit.mean() >= lp_clean.mean() + 0.2, (lp_hit, lp_clean)


def test_sensor_perturbation_names_a_module_of_the_task(env):
    with pytest.raises(ValueError, match="perturbation names module 'push7'"):
        tr.make_train(env, E2E, agents.get("curious"), tr.SensorPerturbation("push7", 3))
    with pytest.raises(ValueError, match="after_epochs must be >= 0"):
        tr.SensorPerturbation("reach", -1)
    # The offset moves exactly the perceived position of the entity (and relative positions).
    offset = env.sensor_offset(1, (0.1, 0.0, 0.0))  # push0's cube: pos and cube - gripper
    np.testing.assert_allclose(np.flatnonzero(offset), [6, 9])
