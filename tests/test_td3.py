"""TD3, the second learner, by known answers: the twin-critic target is the smaller of the two
target critics' values, the actor steps only every policy_delay-th update, the target policy
noise is clipped. (`tests/test_agents.py` trains every registered agent, curious-td3 included,
end to end on the stand-in.)"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_learner import PROBE_HIDDEN, _constant_critic, _probe_batch

from curious_bench.baselines import agents, ddpg, goal_layouts, td3

HP = ddpg.ActorCriticConfig(hidden=PROBE_HIDDEN)


def _state(td3_config=td3.TD3(), obs_size=3, num_modules=2):
    init = jax.jit(td3_config.build(HP).init, static_argnums=(1, 2, 3, 4))
    return init(jax.random.key(1), obs_size, num_modules, 4, goal_layouts.MODULAR)


def _twin(single_params, values):
    """Twin critic parameters whose critic i is the constant values[i]."""
    return jax.tree.map(lambda *xs: jnp.stack(xs),
                        *[_constant_critic(single_params, v) for v in values])


def _first(params):
    return jax.tree.map(lambda x: x[0], params)


@pytest.mark.parametrize("values, smaller", [((-3.0, -7.0), -7.0), ((-9.0, -2.0), -9.0)])
def test_the_twin_target_is_the_smaller_target_critic(values, smaller):
    state = _state()
    state = state.replace(target_critic=_twin(_first(state.critic), values))
    batch = _probe_batch(reward=-1.0)
    target = td3.critic_target(state, HP, td3.TD3(), batch, jax.random.key(0))
    np.testing.assert_allclose(target, -1.0 + HP.gamma * smaller, rtol=1e-6)


def test_both_critics_learn_towards_the_one_target():
    state = _state()
    batch = _probe_batch()
    (loss, q) = td3.critic_loss(state.critic, state, HP, td3.TD3(), batch, jax.random.key(0))
    assert q.shape == (td3.N_CRITICS, batch.obs.shape[0])
    target = td3.critic_target(state, HP, td3.TD3(), batch, jax.random.key(0))
    np.testing.assert_allclose(loss, ((target - q) ** 2).mean(1).sum(), rtol=1e-5)
    assert not np.allclose(q[0], q[1])  # two critics, initialised apart


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_the_actor_steps_every_policy_delay_updates_the_critics_every_update(delay):
    config = td3.TD3(policy_delay=delay)
    ops = config.build(HP)
    state, batch = _state(config), _probe_batch()
    update = jax.jit(ops.update)
    actor_moved, critic_moved = [], []
    for i in range(6):
        new, metrics = update(state, batch, jax.random.key(i))
        actor_moved.append(not _same(new.actor, state.actor))
        critic_moved.append(not _same(new.critic, state.critic))
        state = new
    assert actor_moved == [(i + 1) % delay == 0 for i in range(6)]
    assert all(critic_moved) and int(state.updates) == 6
    assert set(metrics) == {"critic_loss", "actor_loss", "q_mean"}


def _same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_target_policy_noise_is_clipped():
    state = _state()
    x = jax.random.normal(jax.random.key(0), (4096, 3 + 2 + 6))  # obs, one-hot, goal slots
    actor_net, _ = ddpg._networks(HP, 4)
    clean = actor_net.apply(state.target_actor, x)
    wide = td3.TD3(target_noise=10.0, noise_clip=0.3)
    noisy = td3.smoothed_target_action(state, HP, wide, x, jax.random.key(1))
    inside = np.abs(np.asarray(clean)) < 0.7  # away from the action bounds' own clip
    shift = np.abs(np.asarray(noisy - clean))[inside]
    assert shift.max() <= 0.3 + 1e-6 and np.isclose(shift, 0.3, atol=1e-6).mean() > 0.9
    none = td3.smoothed_target_action(state, HP, td3.TD3(noise_clip=0.0), x, jax.random.key(1))
    np.testing.assert_array_equal(none, clean)
    assert np.abs(np.asarray(noisy)).max() <= 1.0


def test_curious_td3_is_curious_with_another_learner():
    curious, other = agents.get("curious"), agents.get("curious-td3")
    assert dataclasses.replace(other, name="curious", description=curious.description,
                               learner=curious.learner) == curious
    assert other.to_dict()["learner"] == {"kind": "TD3", "policy_delay": 2,
                                          "target_noise": 0.2, "noise_clip": 0.5}
    assert "learner" not in curious.to_dict()  # DDPG agents keep their trial ids


def test_bad_td3_settings_are_refused():
    with pytest.raises(ValueError, match="policy_delay >= 1"):
        td3.TD3(policy_delay=0)
