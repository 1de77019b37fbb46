"""Shared fixtures. Compiled programs are shared across tests (session scope) and JAX's
persistent compilation cache is on, so a second run of the suite skips most compilation."""

import os
import pathlib

import jax
import pytest

_CACHE = pathlib.Path(os.environ.get("CURIOUS_BENCH_JAX_CACHE",
                                     pathlib.Path.home() / ".cache" / "curious_bench" / "jax"))
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


@pytest.fixture(scope="session")
def paper_env():
    from curious_bench import tasks

    return tasks.make("ModularFetch-4M2D-v1")
