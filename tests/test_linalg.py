"""The batch-safe Cholesky that the env swaps into MJX (tasks/linalg.py)."""

import subprocess
import sys
import textwrap

import jax
import numpy as np

from curious_bench.tasks import linalg


def _spd(batch, n=17, seed=0):
    x = np.random.default_rng(seed).normal(size=(batch, n, n)).astype(np.float32)
    return x @ x.transpose(0, 2, 1) + n * np.eye(n, dtype=np.float32)


def test_matches_lapack_for_vectors_and_matrices_both_triangles():
    a = _spd(1)[0]
    rng = np.random.default_rng(1)
    b, bm = rng.normal(size=17).astype(np.float32), rng.normal(size=(17, 3)).astype(np.float32)
    for lower in (False, True):
        c = linalg.cho_factor(a, lower=lower)
        ref = jax.scipy.linalg.cho_factor(a, lower=lower)
        tri = np.tril if lower else np.triu
        np.testing.assert_allclose(tri(c[0]), tri(ref[0]), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(linalg.cho_solve(c, b), np.linalg.solve(a, b), rtol=1e-4,
                                   atol=1e-5)
        np.testing.assert_allclose(linalg.cho_solve(c, bm), np.linalg.solve(a, bm), rtol=1e-4,
                                   atol=1e-5)


def test_nested_vmap_with_unbatched_right_hand_side():
    a = _spd(6).reshape(2, 3, 17, 17)
    b = np.arange(17, dtype=np.float32)

    def solve(m):
        return linalg.cho_solve(linalg.cho_factor(m), b)

    x = jax.jit(jax.vmap(jax.vmap(solve)))(a)
    np.testing.assert_allclose(x, np.linalg.solve(a, b[:, None])[..., 0], rtol=1e-4, atol=1e-5)


def test_large_nested_batches_do_not_hang():
    """Batched LAPACK Cholesky can deadlock at batch >= ~128 on 2 cores: run 4 x 256 with a
    timeout in a child process, so a regression fails instead of hanging the suite."""
    code = textwrap.dedent("""
        import jax, numpy as np
        from curious_bench.tasks import linalg
        x = np.random.default_rng(0).normal(size=(1024, 17, 17)).astype(np.float32)
        a = (x @ x.transpose(0, 2, 1) + 17 * np.eye(17, dtype=np.float32)).reshape(4, 256, 17, 17)
        f = lambda m: linalg.cho_solve(linalg.cho_factor(m), m[0])
        out = jax.jit(jax.vmap(jax.vmap(f)))(a)
        for _ in range(20):
            out = jax.jit(jax.vmap(jax.vmap(f)))(a + 0 * out[..., :1, None])
        print("finite", bool(np.isfinite(np.asarray(out)).all()))
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "finite True" in result.stdout


def test_swap_is_scoped():
    before = jax.scipy.linalg.cho_factor
    with linalg.small_cholesky():
        assert jax.scipy.linalg.cho_factor is linalg.cho_factor
    assert jax.scipy.linalg.cho_factor is before
