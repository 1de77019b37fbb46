"""Shared fixtures. Compiled programs are shared across tests (session scope) and JAX's
persistent compilation cache is on, so a second run of the suite skips most compilation."""

import importlib.util
import os
import pathlib
import subprocess
import sys

import pytest

from curious_bench.runtime import enable_compile_cache

enable_compile_cache()  # ~/.cache/curious_bench/jax or $CURIOUS_BENCH_JAX_CACHE, as the CLI


def pytest_collection_modifyitems(items):
    """Files with a slow test first, each file's order kept: pytest-xdist hands out whole files
    in collection order (`--dist loadfile --no-loadscope-reorder`), so the long ones start on
    both workers early and the many short ones fill the end, instead of one worker finishing
    a long file alone."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)


@pytest.fixture(scope="session")
def paper_env():
    from curious_bench import tasks

    return tasks.make("ModularFetch-4M2D-v2")


@pytest.fixture(scope="session")
def benchmark_script():
    """`load(name)`: benchmarks/<name>.py imported as a module (the scripts are no package);
    `load(name, "tools")`: tools/<name>.py."""
    def load(name: str, folder: str = "benchmarks"):
        path = pathlib.Path(__file__).parents[1] / folder / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # a dataclass's string annotations resolve through it
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture(scope="session")
def cli_child():
    """`run(argv, log, plugin, **env)`: `curious-bench ARGV` in a child process with the agent
    plug-in module `plugin` (a file of tests/) loaded and `env` set; its stderr goes to the file
    `log`, so a full pipe can never block it. Returns the exit status."""
    from curious_bench.baselines import agents

    def run(argv, log, plugin: str, **env) -> int:
        env = {**os.environ, agents.PLUGIN_ENV: plugin, **env,
               "PYTHONPATH": os.pathsep.join(filter(None, [str(pathlib.Path(__file__).parent),
                                                           os.environ.get("PYTHONPATH")]))}
        with open(log, "wb") as err:
            child = subprocess.run([sys.executable, "-m", "curious_bench.cli", *argv],
                                   stdout=subprocess.DEVNULL, stderr=err, env=env, timeout=900)
        return child.returncode

    return run
