"""Process set-up shared by the CLI, Ray workers, benchmarks and tests: the compile cache."""

from __future__ import annotations

import os
import pathlib

# Where JAX's persistent compilation cache lives; forwarded to Ray workers.
JAX_CACHE_ENV = "CURIOUS_BENCH_JAX_CACHE"


def enable_compile_cache() -> None:
    """JAX's persistent compilation cache ($CURIOUS_BENCH_JAX_CACHE, default
    ~/.cache/curious_bench/jax): reruns skip most compiles."""
    import jax

    cache = os.environ.get(JAX_CACHE_ENV, str(pathlib.Path.home() / ".cache" / "curious_bench"
                                              / "jax"))
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
