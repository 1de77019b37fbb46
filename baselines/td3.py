"""TD3 (Fujimoto et al., 2018) as a second learner: the worked example of adding one.

What changes against DDPG (`ddpg.py`), and nothing else:
  twin critics        two critics (their parameters stacked on a leading axis of 2, applied
                      with `vmap`); the target uses the smaller of the two target values
  target smoothing    the target action is pi'(s') + clip(sigma~ N(0, 1), -c, c), clipped to
                      the action range
  delayed actor       the actor takes an Adam step every `policy_delay`-th update only
The rest is the agent's shared hyperparameters (`ddpg.ActorCriticConfig`: gamma, learning rates, the
action L2 term, exploration, hidden sizes) and the cycle structure of Baselines HER: the target
networks track the main ones by Polyak averaging once per cycle (`end_cycle`), and the target
is clipped to the return range [-1/(1-gamma), 0] as DDPG's is.

To add a learner, copy this file: a state pytree with `norm` and a static `layout`, pure
`init/act/explore/update/end_cycle`, a frozen config with `build(hp) -> learners.LearnerOps`,
and an agent that names it (`register(dataclasses.replace(agent, learner=...))`, below).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax
from flax import struct

from curious_bench.core.errors import UserError
from curious_bench.core.identity import named

from . import agents, ddpg, goal_layouts, learners
from . import networks as nets
from .replay import Transitions

N_CRITICS = 2


@named("TD3")
@dataclasses.dataclass(frozen=True)
class TD3:
    """TD3's own hyperparameters (the paper's defaults, in units of the action range)."""

    policy_delay: int = 2  # actor (and nothing else) updated every policy_delay-th update
    target_noise: float = 0.2  # sigma~ of the target policy smoothing noise
    noise_clip: float = 0.5  # c: the smoothing noise is clipped to [-c, c]

    def __post_init__(self):
        if self.policy_delay < 1 or self.target_noise < 0 or self.noise_clip < 0:
            raise UserError(f"TD3 needs policy_delay >= 1 and target_noise, noise_clip >= 0, "
                            f"got {self}")

    def build(self, hp: ddpg.ActorCriticConfig) -> learners.LearnerOps:
        return learners.LearnerOps(
            init=lambda key, obs_size, num_modules, action_size, layout: init(
                key, obs_size, num_modules, action_size, hp, layout),
            act=lambda state, obs, module, goal: ddpg.policy(state, hp, obs, module, goal),
            explore=lambda key, action: ddpg.explore(key, action, hp),
            update=lambda state, batch, key: update(state, hp, self, batch, key),
            end_cycle=lambda state: ddpg.polyak_update(state, hp))  # actor and both critics


@struct.dataclass
class TD3State:
    actor: dict
    critic: dict  # twin critics: every leaf has a leading axis of N_CRITICS
    target_actor: dict
    target_critic: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    norm: nets.InputNorm
    updates: jax.Array  # () int32: gradient updates done (the actor's delay counts them)
    layout: goal_layouts.GoalLayout = struct.field(pytree_node=False,
                                                   default=goal_layouts.MODULAR)
    action_size: int = struct.field(pytree_node=False, default=4)


def init(key, obs_size: int, num_modules: int, action_size: int, hp: ddpg.ActorCriticConfig,
         layout: goal_layouts.GoalLayout = goal_layouts.MODULAR) -> TD3State:
    actor_net, critic_net = ddpg._networks(hp, action_size)
    actor_tx, critic_tx = ddpg._optimisers(hp)
    x = jnp.zeros((1, layout.input_size(obs_size, num_modules)))
    actor_key, critic_key = jax.random.split(key)
    actor = actor_net.init(actor_key, x)
    critic = jax.vmap(lambda k: critic_net.init(k, x, jnp.zeros((1, action_size))))(
        jax.random.split(critic_key, N_CRITICS))
    return TD3State(actor, critic, actor, critic, actor_tx.init(actor), critic_tx.init(critic),
                    nets.input_norm_init(obs_size, num_modules), jnp.zeros((), jnp.int32),
                    layout, action_size)


def q_values(critic_params, hp: ddpg.ActorCriticConfig, x, action) -> jax.Array:
    """(N_CRITICS, B): every critic's Q(x, action)."""
    _, critic_net = ddpg._networks(hp, action.shape[-1])
    return jax.vmap(lambda p: critic_net.apply(p, x, action))(critic_params)


def smoothed_target_action(state: TD3State, hp: ddpg.ActorCriticConfig, td3: TD3, x_next, key):
    """pi'(s') + clip(sigma~ N(0, 1), -c, c), clipped to [-1, 1]."""
    actor_net, _ = ddpg._networks(hp, state.action_size)
    action = actor_net.apply(state.target_actor, x_next)
    noise = jnp.clip(td3.target_noise * jax.random.normal(key, action.shape),
                     -td3.noise_clip, td3.noise_clip)
    return jnp.clip(action + noise, -1.0, 1.0)


def critic_target(state: TD3State, hp: ddpg.ActorCriticConfig, td3: TD3, batch: Transitions, key):
    """r + gamma min_i Q'_i(s', a~'), clipped to [-1/(1-gamma), 0] (truncation only)."""
    x_next = state.layout.features(state.norm, batch.next_obs, batch.module, batch.next_goal)
    action = smoothed_target_action(state, hp, td3, x_next, key)
    q_next = jnp.min(q_values(state.target_critic, hp, x_next, action), axis=0)
    target = batch.reward + hp.gamma * q_next
    return jax.lax.stop_gradient(jnp.clip(target, -hp.clip_return, 0.0))


def critic_loss(critic_params, state: TD3State, hp, td3: TD3, batch: Transitions, key):
    """Sum over the twin critics of each one's mean squared error to the shared target."""
    x = state.layout.features(state.norm, batch.obs, batch.module, batch.goal)
    q = q_values(critic_params, hp, x, batch.action)
    target = critic_target(state, hp, td3, batch, key)
    return jnp.sum(jnp.mean((target[None] - q) ** 2, axis=1)), q


def actor_loss(actor_params, state: TD3State, hp: ddpg.ActorCriticConfig, batch: Transitions):
    """-Q_1(s, pi(s)) + action_l2 mean(pi(s)^2): through the first critic only, as TD3."""
    actor_net, _ = ddpg._networks(hp, state.action_size)
    x = state.layout.features(state.norm, batch.obs, batch.module, batch.goal)
    action = actor_net.apply(actor_params, x)
    q1 = q_values(state.critic, hp, x, action)[0]
    return -jnp.mean(q1) + hp.action_l2 * jnp.mean(action ** 2)


def update(state: TD3State, hp: ddpg.ActorCriticConfig, td3: TD3, batch: Transitions, key):
    """One critic step; one actor step when this is a policy_delay-th update (both gradients
    at the current parameters). The smoothing noise comes from the update's own key."""
    noise_key = jax.random.fold_in(key, 1)  # not the key the minibatch was sampled with
    (c_loss, q), c_grad = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critic, state, hp, td3, batch, noise_key)
    a_loss, a_grad = jax.value_and_grad(actor_loss)(state.actor, state, hp, batch)
    actor_tx, critic_tx = ddpg._optimisers(hp)
    c_step, critic_opt = critic_tx.update(c_grad, state.critic_opt, state.critic)
    a_step, actor_opt = actor_tx.update(a_grad, state.actor_opt, state.actor)
    updates = state.updates + 1
    act_now = updates % td3.policy_delay == 0

    def delayed(new, old):
        return jax.tree.map(lambda n, o: jnp.where(act_now, n, o), new, old)

    state = state.replace(
        critic=optax.apply_updates(state.critic, c_step), critic_opt=critic_opt,
        actor=delayed(optax.apply_updates(state.actor, a_step), state.actor),
        actor_opt=delayed(actor_opt, state.actor_opt), updates=updates)
    return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}


CURIOUS_TD3 = agents.register(dataclasses.replace(
    agents.CURIOUS, name="curious-td3",
    description="CURIOUS with TD3 as its learner (twin critics, target policy smoothing, "
                "delayed actor updates) instead of DDPG; everything else as curious",
    learner=TD3()))
