"""MJX's small dense Cholesky solves, made safe to batch on a CPU.

Why: under `jit(vmap(mjx.step))` at a batch of ~128+ on a 2-core CPU, jaxlib's batched LAPACK
Cholesky (`lapack_spotrf_ffi`) can deadlock, both XLA intra-op threads waiting on each other
(shared/DESIGN.md, "Known traps"). MJX calls `jax.scipy.linalg.cho_factor/cho_solve` on nv x nv
matrices (nv = 17 for 2 cubes). Here each is a `custom_vmap` function whose batching rule is a
sequential `lax.map` of the unbatched LAPACK call, so LAPACK only ever sees one matrix, whatever
the nesting of vmaps (seeds x envs). A 17 x 17 factorisation takes about a microsecond, so the loop
costs about as much as the batched call (measured in tests/test_linalg.py's note) and is ~2.5x
faster than a pure-JAX factorisation. The swap is scoped to tracing our own step function, so no
other code in the process sees it.
"""

from __future__ import annotations

import contextlib
import functools

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
from jax.custom_batching import custom_vmap

_LAPACK_CHO_FACTOR = jsl.cho_factor
_LAPACK_CHO_SOLVE = jsl.cho_solve


@functools.cache
def _factor(lower: bool):
    @custom_vmap
    def factor(a):
        return _LAPACK_CHO_FACTOR(a, lower=lower)[0]

    @factor.def_vmap
    def _one_at_a_time(axis_size, in_batched, a):
        del axis_size, in_batched  # the only input, so it is the batched one
        return jax.lax.map(factor, a), True

    return factor


@functools.cache
def _solve(lower: bool):
    @custom_vmap
    def solve(c, b):
        return _LAPACK_CHO_SOLVE((c, lower), b)

    @solve.def_vmap
    def _one_at_a_time(axis_size, in_batched, c, b):
        c, b = (x if batched else jnp.broadcast_to(x, (axis_size,) + x.shape)
                for x, batched in zip((c, b), in_batched))
        return jax.lax.map(lambda cb: solve(*cb), (c, b)), True

    return solve


def cho_factor(a, lower=False, overwrite_a=False, check_finite=True):
    del overwrite_a, check_finite
    return _factor(bool(lower))(jnp.asarray(a)), lower


def cho_solve(c_and_lower, b, overwrite_b=False, check_finite=True):
    del overwrite_b, check_finite
    c, lower = c_and_lower
    return _solve(bool(lower))(jnp.asarray(c), jnp.asarray(b))


@contextlib.contextmanager
def small_cholesky():
    """Within this block, `jax.scipy.linalg.cho_factor/cho_solve` are the batch-safe versions.

    CPU only: the deadlock is in the CPU thread pool, and on a GPU one batched solver call is what
    makes MJX fast, so there the block changes nothing.
    """
    if jax.default_backend() != "cpu":
        yield
        return
    saved = jsl.cho_factor, jsl.cho_solve
    jsl.cho_factor, jsl.cho_solve = cho_factor, cho_solve
    try:
        yield
    finally:
        jsl.cho_factor, jsl.cho_solve = saved
