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


@pytest.fixture(scope="session")
def paper_env():
    from curious_bench import tasks

    return tasks.make("ModularFetch-4M2D-v2")


# 12 epochs x 10 cycles x 2 episodes = 12 000 env steps and 2 400 updates per seed: Reach alone
# on the MJX task is learned by then (test_learning_fetch), and `render` reads its checkpoint.
REACH_TASK = "ModularFetch-1A-v2"


@pytest.fixture(scope="session")
def reach_run(tmp_path_factory):
    """One trained Fetch cell (muvfa-random on Reach, 3 vmapped seeds) through the runner:
    (store path, work dir, `runner.CellResult`). One compile (about a minute here) and about a
    minute of training."""
    from curious_bench import protocol, runner
    from curious_bench.baselines.train import TrainConfig
    from curious_bench.store import Store

    budget = TrainConfig(n_envs=2, n_epochs=12, cycles_per_epoch=10, n_updates=20,
                         batch_size=128, buffer_episodes=1000, n_eval=20)
    cell = protocol.CellSpec(REACH_TASK, "muvfa-random", (0, 1, 2), budget, "test-reach")
    root = tmp_path_factory.mktemp("reach")
    with Store(root / "results.sqlite") as store:
        (result,) = runner.run_cells([cell], store, root / "work")
    return root / "results.sqlite", root / "work", result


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
