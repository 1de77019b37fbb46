"""A pure-JAX Cholesky for MJX's small dense systems, swapped in while an env step is traced.

Why: under `jit(vmap(mjx.step))` at a batch of ~128+ on a 2-core CPU, jaxlib's batched LAPACK
Cholesky (`lapack_spotrf_ffi`) can deadlock, both XLA intra-op threads waiting on each other
(shared/DESIGN.md, "Known traps"). MJX calls `jax.scipy.linalg.cho_factor/cho_solve` on nv x nv
matrices (nv = 17 for 2 cubes), small enough that an unrolled pure-JAX factorisation is cheap and
vectorises over the batch like any other elementwise code. The swap is scoped to tracing our own
step function, so no other code in the process sees it.
"""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl


def cholesky_lower(a: jax.Array) -> jax.Array:
    """Lower-triangular L with L L^T = a, for a small symmetric positive-definite `a`.

    Outer-product form in a rolled loop: O(1) trace and compile size whatever n is.
    """
    n = a.shape[-1]
    rows = jnp.arange(n)

    def column(j, carry):
        rest, l = carry  # rest: the Schur complement still to factor
        col = rest[:, j] / jnp.sqrt(jnp.maximum(rest[j, j], 1e-30))
        col = jnp.where(rows >= j, col, 0.0)
        return rest - jnp.outer(col, col), l.at[:, j].set(col)

    return jax.lax.fori_loop(0, n, column, (a, jnp.zeros_like(a)))[1]


def _solve_lower(l: jax.Array, b: jax.Array) -> jax.Array:
    """Solve L y = b by forward substitution (b a vector)."""
    def row(i, y):
        return y.at[i].set((b[i] - l[i] @ y) / l[i, i])

    return jax.lax.fori_loop(0, l.shape[-1], row, jnp.zeros_like(b))


def _solve_upper(u: jax.Array, y: jax.Array) -> jax.Array:
    """Solve U x = y by backward substitution (y a vector)."""
    n = u.shape[-1]

    def row(k, x):
        i = n - 1 - k
        return x.at[i].set((y[i] - u[i] @ x) / u[i, i])

    return jax.lax.fori_loop(0, n, row, jnp.zeros_like(y))


def cho_factor(a, lower=False, overwrite_a=False, check_finite=True):
    del overwrite_a, check_finite
    l = cholesky_lower(a)
    return (l if lower else l.T), lower


def cho_solve(c_and_lower, b, overwrite_b=False, check_finite=True):
    del overwrite_b, check_finite
    c, lower = c_and_lower
    l, b = (c if lower else c.T), jnp.asarray(b)
    solve = lambda v: _solve_upper(l.T, _solve_lower(l, v))
    return solve(b) if b.ndim == 1 else jax.vmap(solve, in_axes=1, out_axes=1)(b)


@contextlib.contextmanager
def small_cholesky():
    """Within this block, `jax.scipy.linalg.cho_factor/cho_solve` are the pure-JAX versions."""
    saved = jsl.cho_factor, jsl.cho_solve
    jsl.cho_factor, jsl.cho_solve = cho_factor, cho_solve
    try:
        yield
    finally:
        jsl.cho_factor, jsl.cho_solve = saved
