"""DDPG as pure functions, with the Baselines HER hyperparameters (SPEC §2); inputs follow the
learner's goal layout (M-UVFA or flat HER, `goal_layouts`). `DDPG` (the last class here) is the
default learner of every agent (`learners.py` is the seam; `td3.py` the second learner).

Fetch episodes only truncate, so the critic always bootstraps (no terminal mask); its target is
clipped to [-1/(1-γ), 0], the range of returns of a -1/0 reward.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import jax
import jax.numpy as jnp
import optax
from flax import struct

from curious_bench.core.identity import named

from . import goal_layouts, learners
from . import networks as nets
from .replay import Transitions


@dataclasses.dataclass(frozen=True)
class ActorCriticConfig:
    """The actor-critic hyperparameters of an agent, shared by its learner (DDPG or TD3)."""

    gamma: float = 0.98  # 1 - 1/T at T = 50
    polyak: float = 0.95  # target <- polyak * target + (1 - polyak) * main, once per cycle
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    action_l2: float = 1.0  # weight of mean(a²) in the actor loss (max_u = 1)
    noise_sigma: float = 0.2  # Gaussian exploration noise, as a fraction of max action
    random_eps: float = 0.3  # share of uniformly random exploration actions
    hidden: Sequence[int] = nets.HIDDEN

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))  # hashable: configs are jit-static

    @property
    def clip_return(self) -> float:
        return 1.0 / (1.0 - self.gamma)


@struct.dataclass
class Learner:
    actor: dict
    critic: dict
    target_actor: dict
    target_critic: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    norm: nets.InputNorm
    # How goals enter the networks (modular M-UVFA or flat HER): static, so it is part of the
    # program, not of the arrays a checkpoint stores.
    layout: goal_layouts.GoalLayout = struct.field(pytree_node=False,
                                                   default=goal_layouts.MODULAR)
    action_size: int = struct.field(pytree_node=False, default=4)


def _networks(config: ActorCriticConfig, action_size: int):
    hidden = tuple(config.hidden)
    return nets.Actor(action_size, hidden), nets.Critic(hidden)


def _optimisers(config: ActorCriticConfig):
    return optax.adam(config.actor_lr), optax.adam(config.critic_lr)


def init(key: jax.Array, obs_size: int, num_modules: int, action_size: int,
         config: ActorCriticConfig,
         layout: goal_layouts.GoalLayout = goal_layouts.MODULAR) -> Learner:
    actor_net, critic_net = _networks(config, action_size)
    actor_opt, critic_opt = _optimisers(config)
    x = jnp.zeros((1, layout.input_size(obs_size, num_modules)))
    actor_key, critic_key = jax.random.split(key)
    actor = actor_net.init(actor_key, x)
    critic = critic_net.init(critic_key, x, jnp.zeros((1, action_size)))
    return Learner(actor, critic, actor, critic, actor_opt.init(actor), critic_opt.init(critic),
                   nets.input_norm_init(obs_size, num_modules), layout, action_size)


def policy(learner: Learner, config: ActorCriticConfig, obs, module, goal) -> jax.Array:
    """Noise-free actions of the main actor (evaluation mode)."""
    actor_net, _ = _networks(config, learner.action_size)
    return actor_net.apply(learner.actor, learner.layout.features(learner.norm, obs, module, goal))


def explore(key: jax.Array, action: jax.Array, config: ActorCriticConfig) -> jax.Array:
    """Baselines' exploration: a + σ·N(0,1), clipped; w.p. random_eps a uniform action instead."""
    noise_key, coin_key, uniform_key = jax.random.split(key, 3)
    noisy = jnp.clip(action + config.noise_sigma * jax.random.normal(noise_key, action.shape),
                     -1.0, 1.0)
    uniform = jax.random.uniform(uniform_key, action.shape, minval=-1.0, maxval=1.0)
    coin = jax.random.bernoulli(coin_key, config.random_eps, action.shape[:-1])
    return jnp.where(coin[..., None], uniform, noisy)


# ---- losses --------------------------------------------------------------------------------

def critic_target(learner: Learner, config: ActorCriticConfig, batch: Transitions) -> jax.Array:
    """r + γ Q'(s', π'(s')), clipped to [-1/(1-γ), 0]; always bootstraps (truncation only)."""
    actor_net, critic_net = _networks(config, batch.action.shape[-1])
    x_next = learner.layout.features(learner.norm, batch.next_obs, batch.module, batch.next_goal)
    q_next = critic_net.apply(learner.target_critic, x_next,
                              actor_net.apply(learner.target_actor, x_next))
    target = batch.reward + config.gamma * q_next
    return jax.lax.stop_gradient(jnp.clip(target, -config.clip_return, 0.0))


def critic_loss(critic_params, learner: Learner, config: ActorCriticConfig, batch: Transitions):
    _, critic_net = _networks(config, batch.action.shape[-1])
    x = learner.layout.features(learner.norm, batch.obs, batch.module, batch.goal)
    q = critic_net.apply(critic_params, x, batch.action)
    return jnp.mean((critic_target(learner, config, batch) - q) ** 2), q


def actor_loss(actor_params, learner: Learner, config: ActorCriticConfig, batch: Transitions):
    """-Q(s, π(s)) + action_l2 · mean(π(s)²), through the main critic."""
    actor_net, critic_net = _networks(config, batch.action.shape[-1])
    x = learner.layout.features(learner.norm, batch.obs, batch.module, batch.goal)
    action = actor_net.apply(actor_params, x)
    q = critic_net.apply(learner.critic, x, action)
    return -jnp.mean(q) + config.action_l2 * jnp.mean(action ** 2)


# ---- updates -------------------------------------------------------------------------------

def update(learner: Learner, config: ActorCriticConfig, batch: Transitions) -> tuple[Learner, dict]:
    """One Adam step on critic and actor, both gradients taken at the current parameters
    (as Baselines does)."""
    (c_loss, q), c_grad = jax.value_and_grad(critic_loss, has_aux=True)(
        learner.critic, learner, config, batch)
    a_loss, a_grad = jax.value_and_grad(actor_loss)(learner.actor, learner, config, batch)
    actor_tx, critic_tx = _optimisers(config)
    a_step, actor_opt = actor_tx.update(a_grad, learner.actor_opt, learner.actor)
    c_step, critic_opt = critic_tx.update(c_grad, learner.critic_opt, learner.critic)
    learner = learner.replace(actor=optax.apply_updates(learner.actor, a_step),
                              critic=optax.apply_updates(learner.critic, c_step),
                              actor_opt=actor_opt, critic_opt=critic_opt)
    return learner, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}


def polyak_update(learner: Learner, config: ActorCriticConfig) -> Learner:
    """Targets track the main networks slowly; called once per cycle."""
    def mix(target, main):
        return config.polyak * target + (1.0 - config.polyak) * main
    return learner.replace(target_actor=jax.tree.map(mix, learner.target_actor, learner.actor),
                           target_critic=jax.tree.map(mix, learner.target_critic, learner.critic))


# ---- the learner seam --------------------------------------------------------------------------

@named("DDPG")
@dataclasses.dataclass(frozen=True)
class DDPG:
    """DDPG as a learner (`learners.LearnerOps`): one critic, both gradients at the current
    parameters every update, Polyak targets once per cycle (Baselines HER)."""

    def build(self, hp: ActorCriticConfig) -> learners.LearnerOps:
        return learners.LearnerOps(
            init=lambda key, obs_size, num_modules, action_size, layout: init(
                key, obs_size, num_modules, action_size, hp, layout),
            act=lambda learner, obs, module, goal: policy(learner, hp, obs, module, goal),
            explore=lambda key, action: explore(key, action, hp),
            update=lambda learner, batch, key: update(learner, hp, batch),
            end_cycle=lambda learner: polyak_update(learner, hp))


def compiled_update(env, batch: int, config: ActorCriticConfig):
    """(compiled `update`, learner, minibatch, XLA's FLOP count of one update) at `batch` rows
    of random transitions on `env`'s shapes with `config`'s networks (M-UVFA layout): what an
    update costs, for the learner-peak benchmark and the learnability table."""
    learner = jax.jit(init, static_argnums=(1, 2, 3, 4, 5))(
        jax.random.PRNGKey(0), env.observation_size, env.num_modules, env.action_size, config,
        goal_layouts.MODULAR)
    key = jax.random.split(jax.random.PRNGKey(1), 4)
    minibatch = Transitions(
        obs=jax.random.normal(key[0], (batch, env.observation_size)),
        action=jax.random.uniform(key[1], (batch, env.action_size), minval=-1, maxval=1),
        next_obs=jax.random.normal(key[2], (batch, env.observation_size)),
        module=jax.random.randint(key[3], (batch,), 0, env.num_modules),
        goal=jnp.zeros((batch, 3)), next_goal=jnp.zeros((batch, 3)),
        reward=-jnp.ones((batch,)), episode=jnp.zeros(batch, jnp.int32),
        t=jnp.zeros(batch, jnp.int32), future_t=jnp.ones(batch, jnp.int32),
        relabelled=jnp.zeros(batch, bool))
    compiled = jax.jit(lambda lr, b: update(lr, config, b)[0]).lower(learner, minibatch).compile()
    analysis = compiled.cost_analysis()
    analysis = analysis[0] if isinstance(analysis, (list, tuple)) else analysis
    return compiled, learner, minibatch, float(analysis.get("flops", float("nan")))


def flops_per_sample_update(env, config: ActorCriticConfig, batch: int) -> float:
    """XLA's FLOP count of one compiled update at `batch` rows, over the batch."""
    return compiled_update(env, batch, config)[3] / batch

