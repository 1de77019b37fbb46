import jax
import jax.numpy as jnp
import numpy as np

from curious_bench.tasks import linalg


def test_pure_jax_cholesky_matches_lapack():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(17, 17)).astype(np.float32)
    a = x @ x.T + 17 * np.eye(17, dtype=np.float32)
    b, bm = rng.normal(size=17).astype(np.float32), rng.normal(size=(17, 3)).astype(np.float32)
    for lower in (False, True):
        c = linalg.cho_factor(jnp.asarray(a), lower=lower)
        ref = jax.scipy.linalg.cho_factor(jnp.asarray(a), lower=lower)
        tri = np.tril if lower else np.triu
        np.testing.assert_allclose(c[0], tri(ref[0]), rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(linalg.cho_solve(c, b), np.linalg.solve(a, b), rtol=1e-4,
                                   atol=1e-5)
        np.testing.assert_allclose(linalg.cho_solve(c, bm), np.linalg.solve(a, bm), rtol=1e-4,
                                   atol=1e-5)


def test_swap_is_scoped():
    before = jax.scipy.linalg.cho_factor
    with linalg.small_cholesky():
        assert jax.scipy.linalg.cho_factor is linalg.cho_factor
    assert jax.scipy.linalg.cho_factor is before
