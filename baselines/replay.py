"""Episode replay as a pytree, with in-jit HER "future" relabelling (SPEC section 2).

The buffer is circular with a fixed capacity in episodes. Sampling draws (episode, t) uniformly
among stored episodes (or by per-sample episode weights, for CURIOUS's per-module buffers), and
with probability `future_p` replaces the goal by the training module's outcome at a future step.

Future-step convention (checked against openai/baselines her/her_sampler.py): Baselines stores
achieved goals ag[0..T] and draws `future_t = t + 1 + floor(U * (T - t))`, i.e. t' uniform in
[t + 1, T], and computes the reward from ag[t + 1]. So t' = t + 1 (the outcome this very
transition reaches, reward 0) is included and the outcome *before* the action (t' = t) is not.
We do the same.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from curious_bench.core.goals import GOAL_SIZE

HER_K = 4


def future_p(k: int = HER_K) -> float:
    """Share of relabelled transitions: k relabelled per original one, 1 - 1/(1+k) (0.8 at k=4)."""
    return 1.0 - 1.0 / (1.0 + k)


@struct.dataclass
class Episodes:
    """A batch of episodes (leading axis E). Index t runs over states 0..T, actions 0..T-1."""

    obs: jax.Array  # (E, T+1, D)
    actions: jax.Array  # (E, T, A)
    outcomes: jax.Array  # (E, T+1, N, 3)
    gripper: jax.Array  # (E, T+1, 3)
    goals: jax.Array  # (E, T+1, N, 3): Stack goals move, so goals are stored per step
    module: jax.Array  # (E,) int32: the module the episode was collected for
    moved: jax.Array  # (E, N) bool: did each module's outcome move (interest replay)

    @property
    def horizon(self) -> int:
        return self.actions.shape[1]


@struct.dataclass
class ReplayBuffer:
    episodes: Episodes  # leading axis = capacity
    insert_at: jax.Array  # () int32: next slot to write
    size: jax.Array  # () int32: number of stored episodes (<= capacity)

    @property
    def capacity(self) -> int:
        return self.episodes.module.shape[0]


@struct.dataclass
class Transitions:
    obs: jax.Array  # (B, D)
    action: jax.Array  # (B, A)
    next_obs: jax.Array  # (B, D)
    module: jax.Array  # (B,) the training module (descriptor fed to the networks)
    goal: jax.Array  # (B, 3) goal seen at s_t
    next_goal: jax.Array  # (B, 3) goal seen at s_{t+1} (differs from `goal` only for Stack)
    reward: jax.Array  # (B,) recomputed for (module, next_goal)
    # Bookkeeping for tests and diagnostics:
    episode: jax.Array  # (B,) buffer slot
    t: jax.Array  # (B,)
    future_t: jax.Array  # (B,) the step whose outcome became the goal (meaningful if relabelled)
    relabelled: jax.Array  # (B,) bool


def init(capacity: int, horizon: int, obs_size: int, num_modules: int,
         action_size: int = 4) -> ReplayBuffer:
    c, t, n, g = capacity, horizon, num_modules, GOAL_SIZE
    episodes = Episodes(
        obs=jnp.zeros((c, t + 1, obs_size)), actions=jnp.zeros((c, t, action_size)),
        outcomes=jnp.zeros((c, t + 1, n, g)), gripper=jnp.zeros((c, t + 1, 3)),
        goals=jnp.zeros((c, t + 1, n, g)), module=jnp.zeros((c,), jnp.int32),
        moved=jnp.zeros((c, n), bool))
    return ReplayBuffer(episodes, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def add(buffer: ReplayBuffer, episodes: Episodes) -> ReplayBuffer:
    """Write E episodes at the insertion point, overwriting the oldest ones (E <= capacity)."""
    e = episodes.module.shape[0]
    if e > buffer.capacity:
        raise ValueError(f"cannot add {e} episodes to a buffer of {buffer.capacity}")
    slots = (buffer.insert_at + jnp.arange(e)) % buffer.capacity
    stored = jax.tree.map(lambda old, new: old.at[slots].set(new.astype(old.dtype)),
                          buffer.episodes, episodes)
    return ReplayBuffer(stored, (buffer.insert_at + e) % buffer.capacity,
                        jnp.minimum(buffer.size + e, buffer.capacity))


def stored_mask(buffer: ReplayBuffer) -> jax.Array:
    """(capacity,) bool: slots holding an episode (slots fill from 0 before wrapping)."""
    return jnp.arange(buffer.capacity) < buffer.size


def _draw_episodes(key, buffer: ReplayBuffer, batch_size: int, episode_weights, weight_row):
    """Slots drawn uniformly among stored episodes, or by row `weight_row[b]` of
    `episode_weights` (G, capacity). A row with no weight on a stored episode falls back to
    uniform over stored episodes, so a module whose buffer is still empty gets ordinary samples."""
    stored = stored_mask(buffer).astype(jnp.float32)
    if episode_weights is None:
        return jax.random.choice(key, buffer.capacity, (batch_size,), p=stored / stored.sum())
    weights = episode_weights * stored
    weights = jnp.where(weights.sum(-1, keepdims=True) > 0, weights, stored)
    cdf = jnp.cumsum(weights, axis=-1)  # inverse-CDF sampling: O(G*C + B log C), not O(B*C)
    u = jax.random.uniform(key, (batch_size,)) * cdf[weight_row, -1]
    return jnp.minimum(search_rows(cdf, weight_row, u), buffer.capacity - 1)


def search_rows(cdf: jax.Array, row: jax.Array, x: jax.Array) -> jax.Array:
    """(B,) int32: for each b, the first index j with cdf[row[b], j] > x[b] (C if none), i.e.
    `searchsorted(cdf[row[b]], x[b], side="right")` for non-decreasing rows of cdf (G, C).

    A binary search of all B samples at once, gathering B entries of cdf per step, so no
    (B, C) copy of the rows is ever built (at the paper's budget: 256 x 20000 per update)."""
    c = cdf.shape[-1]

    def step(_, bounds):
        lo, hi = bounds
        mid = (lo + hi) // 2
        right = cdf[row, jnp.minimum(mid, c - 1)] <= x  # the answer lies after mid
        active = lo < hi
        return jnp.where(active & right, mid + 1, lo), jnp.where(active & ~right, mid, hi)

    lo, hi = jnp.zeros_like(row, jnp.int32), jnp.full_like(row, c, jnp.int32)
    lo, _ = jax.lax.fori_loop(0, c.bit_length(), step, (lo, hi))  # halves [lo, hi] per step
    return lo


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int,
           compute_reward: Callable, *, train_module: jax.Array | None = None,
           relabel_p: float = future_p(), episode_weights: jax.Array | None = None,
           weight_row: jax.Array | None = None) -> Transitions:
    """A minibatch of `batch_size` HER-relabelled transitions.

    compute_reward: the task's pure, batched `(module, achieved, goal, gripper) -> (r, success)`.
    train_module: (B,) module descriptor per sample; None means each episode's own module.
        With another module m*, the goal is module m*'s goal from that episode (the env samples
        one per module) or, if relabelled, m*'s own future outcome (cross-module learning).
    relabel_p: probability of a future-outcome goal (0.8 = HER's k = 4).
    episode_weights: optional (G, capacity) non-negative weights, e.g. one `moved` mask per
        module; sample b is drawn from row `weight_row[b]` ((B,) int, default row 0).
    Stored slots only are ever drawn; an all-zero row falls back to uniform over stored slots.
    """
    ep_key, t_key, her_key, offset_key = jax.random.split(key, 4)
    if episode_weights is not None and weight_row is None:
        weight_row = jnp.zeros((batch_size,), jnp.int32)
    episode = _draw_episodes(ep_key, buffer, batch_size, episode_weights, weight_row)
    horizon = buffer.episodes.horizon
    t = jax.random.randint(t_key, (batch_size,), 0, horizon)
    relabelled = jax.random.uniform(her_key, (batch_size,)) < relabel_p
    offset = jnp.floor(jax.random.uniform(offset_key, (batch_size,)) * (horizon - t))
    future_t = jnp.minimum(t + 1 + offset.astype(jnp.int32), horizon)  # uniform in [t+1, T]
    eps = buffer.episodes
    module = eps.module[episode] if train_module is None else train_module
    future_outcome = eps.outcomes[episode, future_t, module]
    goal = jnp.where(relabelled[:, None], future_outcome, eps.goals[episode, t, module])
    next_goal = jnp.where(relabelled[:, None], future_outcome, eps.goals[episode, t + 1, module])
    reward, _ = compute_reward(module, eps.outcomes[episode, t + 1, module], next_goal,
                               eps.gripper[episode, t + 1])
    return Transitions(obs=eps.obs[episode, t], action=eps.actions[episode, t],
                       next_obs=eps.obs[episode, t + 1], module=module, goal=goal,
                       next_goal=next_goal, reward=reward, episode=episode, t=t,
                       future_t=future_t, relabelled=relabelled)


def moved_weights(buffer: ReplayBuffer) -> jax.Array:
    """(N, capacity) 0/1 weights: row i marks stored episodes in which module i's outcome moved
    (CURIOUS's "interesting for module i"). Pass as `episode_weights` with `weight_row`."""
    return (buffer.episodes.moved.T & stored_mask(buffer)).astype(jnp.float32)
