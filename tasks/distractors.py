"""Out-of-reach distractor cubes as a pure-JAX random walk (the original's "virtual" cubes).

They have no contacts, so they cost no physics: adding distractors only adds a few vector ops.
Start positions are lattice slots behind the gripper's reach with a small jitter, so they start at
least MIN_SEPARATION apart without a rejection loop.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import scene

MIN_SEPARATION = 0.05
BOX_LOW = np.array([0.44, -0.32])  # x beyond the gripper's reach (|x| <= 0.25)
BOX_HIGH = np.array([0.66, 0.32])
_LATTICE = np.array([(x, y) for x in (0.47, 0.55, 0.63) for y in np.arange(-0.28, 0.29, 0.08)])
_JITTER = 0.01


def init(rng: jax.Array, n: int) -> jax.Array:
    """(n, 3) start positions: distinct lattice slots + jitter, resting on the table."""
    if n == 0:
        return jnp.zeros((0, 3))
    slot_rng, jitter_rng = jax.random.split(rng)
    slots = jax.random.permutation(slot_rng, _LATTICE.shape[0])[:n]
    xy = jnp.asarray(_LATTICE)[slots] + jax.random.uniform(
        jitter_rng, (n, 2), minval=-_JITTER, maxval=_JITTER)
    return jnp.concatenate([xy, jnp.full((n, 1), scene.CUBE_REST_Z)], axis=1)


def walk(rng: jax.Array, positions: jax.Array, sigma: float) -> jax.Array:
    """One Gaussian step per distractor in xy, kept in the box and >= MIN_SEPARATION apart.

    A step is taken only if the new position is clear of every other distractor's current *and*
    proposed position, so the separation holds whichever of the others move.
    """
    n = positions.shape[0]
    if n == 0:
        return positions
    xy = positions[:, :2]
    proposal = jnp.clip(xy + sigma * jax.random.normal(rng, xy.shape), BOX_LOW, BOX_HIGH)
    others = ~jnp.eye(n, dtype=bool)

    def clear_of(points):
        dist = jnp.linalg.norm(proposal[:, None, :] - points[None, :, :], axis=-1)
        return jnp.all((dist >= MIN_SEPARATION) | ~others, axis=1)

    accept = clear_of(xy) & clear_of(proposal)
    new_xy = jnp.where(accept[:, None], proposal, xy)
    return positions.at[:, :2].set(new_xy)
