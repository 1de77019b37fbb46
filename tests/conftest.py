"""Shared fixtures. Compiled programs are shared across tests (session scope) and JAX's
persistent compilation cache is on, so a second run of the suite skips most compilation."""

import pytest

from curious_bench.cli import enable_compile_cache

enable_compile_cache()  # ~/.cache/curious_bench/jax or $CURIOUS_BENCH_JAX_CACHE, as the CLI


@pytest.fixture(scope="session")
def paper_env():
    from curious_bench import tasks

    return tasks.make("ModularFetch-4M2D-v2")
