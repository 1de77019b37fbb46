"""M-UVFA networks and the running observation/goal normaliser (SPEC section 2).

One actor and one critic serve all modules: their input is observation ⊕ module one-hot ⊕ a 3N
goal vector that is zero except the active module's 3 slots.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

from curious_bench.core.goals import GOAL_SIZE

HIDDEN = (256, 256, 256)
NORM_CLIP = 5.0  # normalised inputs are clipped to ±5 (Baselines' clip_range)
NORM_EPS = 0.01  # std floor (Baselines' norm_eps)


def policy_input(obs: jax.Array, module: jax.Array, goal: jax.Array,
                 num_modules: int) -> jax.Array:
    """obs (..., D) ⊕ one_hot(module) (..., N) ⊕ goal placed in module's slots (..., 3N)."""
    one_hot = jax.nn.one_hot(module, num_modules, dtype=obs.dtype)
    slots = one_hot[..., :, None] * goal[..., None, :]  # (..., N, 3), zero off the active module
    return jnp.concatenate([obs, one_hot, slots.reshape(*slots.shape[:-2], -1)], axis=-1)


class MLP(nn.Module):
    hidden: Sequence[int]
    out: int

    @nn.compact
    def __call__(self, x):
        for width in self.hidden:
            x = nn.relu(nn.Dense(width)(x))
        return nn.Dense(self.out)(x)


class Actor(nn.Module):
    """Deterministic policy: tanh keeps actions in [-1, 1] (max_u = 1)."""

    action_size: int = 4
    hidden: Sequence[int] = HIDDEN

    @nn.compact
    def __call__(self, x):
        return jnp.tanh(MLP(self.hidden, self.action_size)(x))


class Critic(nn.Module):
    hidden: Sequence[int] = HIDDEN

    @nn.compact
    def __call__(self, x, action):
        return MLP(self.hidden, 1)(jnp.concatenate([x, action], axis=-1))[..., 0]


# ---- running mean/std ----------------------------------------------------------------------

@struct.dataclass
class RunningNorm:
    """Running mean/variance over rows of shape `mean.shape` (Chan's parallel merge, float32-safe
    unlike Baselines' sum/sumsq). A leading "group" axis lets the goal normaliser keep one set of
    statistics per module, so the zeros in inactive goal slots never bias a module's stats."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array


def norm_init(shape) -> RunningNorm:
    return RunningNorm(jnp.zeros(shape), jnp.ones(shape), jnp.zeros(shape))


def norm_update(norm: RunningNorm, x: jax.Array, weight: jax.Array | None = None) -> RunningNorm:
    """Merge a batch x (B, *shape); `weight` (B, *shape) selects which entries count (0/1)."""
    w = jnp.ones_like(x) if weight is None else jnp.broadcast_to(weight, x.shape)
    n = w.sum(0)
    batch_mean = (w * x).sum(0) / jnp.maximum(n, 1.0)
    batch_var = (w * (x - batch_mean) ** 2).sum(0) / jnp.maximum(n, 1.0)
    total = norm.count + n
    frac = n / jnp.maximum(total, 1.0)
    delta = batch_mean - norm.mean
    mean = norm.mean + frac * delta
    m2 = norm.var * norm.count + batch_var * n + delta ** 2 * norm.count * frac
    var = jnp.where(total > 0, m2 / jnp.maximum(total, 1.0), norm.var)
    return RunningNorm(mean, var, total)


def normalize(norm: RunningNorm, x: jax.Array) -> jax.Array:
    std = jnp.maximum(jnp.sqrt(norm.var), NORM_EPS)
    return jnp.clip((x - norm.mean) / std, -NORM_CLIP, NORM_CLIP)


# ---- normalised M-UVFA features ------------------------------------------------------------

@struct.dataclass
class InputNorm:
    obs: RunningNorm  # (D,)
    goal: RunningNorm  # (N, 3): one row per module

    @property
    def num_modules(self) -> int:
        return self.goal.mean.shape[0]


def input_norm_init(obs_size: int, num_modules: int) -> InputNorm:
    return InputNorm(norm_init((obs_size,)), norm_init((num_modules, GOAL_SIZE)))


def input_norm_update(norm: InputNorm, obs, module, goal) -> InputNorm:
    """obs (B, D), module (B,), goal (B, 3): each goal updates only its own module's row."""
    n = norm.num_modules
    placed = jnp.broadcast_to(goal[:, None, :], (goal.shape[0], n, GOAL_SIZE))
    mask = jax.nn.one_hot(module, n)[:, :, None]
    return InputNorm(norm_update(norm.obs, obs), norm_update(norm.goal, placed, mask))


def features(norm: InputNorm, obs, module, goal) -> jax.Array:
    """The network input: normalised obs and goal, laid out by `policy_input`."""
    goal_norm = RunningNorm(norm.goal.mean[module], norm.goal.var[module], norm.goal.count[module])
    return policy_input(normalize(norm.obs, obs), module, normalize(goal_norm, goal),
                        norm.num_modules)
