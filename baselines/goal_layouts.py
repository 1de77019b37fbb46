"""Goal layouts: how goals reach the networks, how HER relabels them and how rewards are judged.

A layout is a bundle of small pure functions, selected by `Agent.goal_layout`, so the modular
agents and flat HER share one training loop and differ only here (SPEC section 2, Baselines):

- "modular" (M-UVFA): input obs ⊕ one-hot(module) ⊕ 3N goal vector with only the active
  module's slots filled; HER replaces the active module's goal by its future outcome; the reward
  is that module's.
- "flat" (flat HER): one goal made of all N modules' goals concatenated (3N) and no module
  descriptor; input obs ⊕ 3N goal. HER replaces the *whole* goal vector by all modules' outcomes
  at one future step t' of the episode (p = 0.8 at k = 4), and the reward is 0 only when every
  module's constraint holds (distance per module, including distractors: the joint goal space),
  -1 otherwise. Every goal row of the normaliser updates from every sample.

The layout travels with the learner (`ddpg.Learner.layout`, static pytree metadata), so DDPG's
losses and the policy read their features from the learner they are given.

Flat evaluation (our choice, for comparable records): an evaluation episode "for module i" resets
the env with module i; the flat policy sees all N goals and the episode succeeds when module i's
own final-step constraint holds (the env's success metric for module i). Per-module success of
flat HER is thus measured on the same goals and rule as the modular agents, while the policy
was trained for the joint goal.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from curious_bench.core.goals import GOAL_SIZE
from curious_bench.core.registry import lookup

from . import networks as nets
from . import replay


class GoalLayout(NamedTuple):
    name: str
    input_size: Callable[[int, int], int]  # (obs_size, N) -> network input width
    features: Callable  # (norm, obs (..., D), module (...), goal) -> network input
    policy_goal: Callable  # (goals (N, 3), module ()) -> the goal the policy is given
    sample: Callable  # replay.sample's signature -> Transitions in this layout
    norm_update: Callable  # (norm, obs (B, D), module (B,), goal) -> norm


# ---- modular (M-UVFA) ----------------------------------------------------------------------

def _modular_policy_goal(goals: jax.Array, module: jax.Array) -> jax.Array:
    return goals[module]


MODULAR = GoalLayout("modular", lambda obs_size, n: obs_size + (1 + GOAL_SIZE) * n, nets.features,
                     _modular_policy_goal, replay.sample, nets.input_norm_update)


# ---- flat HER ------------------------------------------------------------------------------

def flat_input_size(obs_size: int, num_modules: int) -> int:
    return obs_size + GOAL_SIZE * num_modules


def flat_features(norm: nets.InputNorm, obs: jax.Array, module: jax.Array,
                  goal: jax.Array) -> jax.Array:
    """normalise(obs) ⊕ normalise(goal).reshape(3N): goal (..., N, 3), each row by its module's
    statistics; `module` is ignored (no descriptor)."""
    del module
    flat_goal = nets.normalize(norm.goal, goal)
    return jnp.concatenate([nets.normalize(norm.obs, obs),
                            flat_goal.reshape(*flat_goal.shape[:-2], -1)], axis=-1)


def flat_policy_goal(goals: jax.Array, module: jax.Array) -> jax.Array:
    del module
    return goals  # the policy sees every module's goal


def flat_reward(compute_reward: Callable, achieved: jax.Array, goal: jax.Array,
                gripper: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Joint sparse reward: achieved, goal (B, N, 3), gripper (B, 3) -> (reward, success) (B,),
    success when every module's own constraint (the task's `compute_reward`) holds."""
    ids = jnp.arange(goal.shape[-2])
    _, each = compute_reward(ids, achieved, goal, gripper[..., None, :])
    success = jnp.all(each, axis=-1)
    return success.astype(jnp.float32) - 1.0, success


def _no_reward(module, achieved, goal, gripper):
    return jnp.zeros(module.shape), jnp.zeros(module.shape, bool)


def flat_relabel(buffer: replay.ReplayBuffer, key: jax.Array, batch_size: int,
                 compute_reward: Callable, *, train_module: jax.Array | None = None,
                 relabel_p: float = replay.future_p(), episode_weights: jax.Array | None = None,
                 weight_row: jax.Array | None = None) -> replay.Transitions:
    """A flat-HER minibatch; goal and next_goal are (B, N, 3).

    Episodes, steps t, future steps t' (uniform in [t+1, T]) and the relabel coin are drawn
    exactly as `replay.sample` draws them (same key, same distribution); a relabelled sample takes
    all modules' outcomes at its one t' as its goal, and the joint reward is recomputed."""
    if train_module is not None:
        raise ValueError("flat goal layout has no module descriptor: train_module must be None")
    idx = replay.sample(buffer, key, batch_size, _no_reward, relabel_p=relabel_p,
                        episode_weights=episode_weights, weight_row=weight_row)
    eps, e, t = buffer.episodes, idx.episode, idx.t
    future = eps.outcomes[e, idx.future_t]  # (B, N, 3): one t' for every module
    relabel = idx.relabelled[:, None, None]
    goal = jnp.where(relabel, future, eps.goals[e, t])
    next_goal = jnp.where(relabel, future, eps.goals[e, t + 1])
    reward, _ = flat_reward(compute_reward, eps.outcomes[e, t + 1], next_goal,
                            eps.gripper[e, t + 1])
    return idx.replace(goal=goal, next_goal=next_goal, reward=reward)


def flat_norm_update(norm: nets.InputNorm, obs: jax.Array, module: jax.Array,
                     goal: jax.Array) -> nets.InputNorm:
    """obs (B, D), goal (B, N, 3): every module's goal row updates from every sample."""
    del module
    return nets.InputNorm(nets.norm_update(norm.obs, obs), nets.norm_update(norm.goal, goal))


FLAT = GoalLayout("flat", flat_input_size, flat_features, flat_policy_goal, flat_relabel,
                  flat_norm_update)

_LAYOUTS = {layout.name: layout for layout in (MODULAR, FLAT)}


def get(name: str) -> GoalLayout:
    return lookup("goal layout", name, _LAYOUTS)
