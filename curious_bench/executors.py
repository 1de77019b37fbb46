"""Where cells run. An executor maps a picklable one-argument function over items and yields
the results as they complete (in any order); the driver (`runner.run_cells`) writes each one to
the store as it arrives, so an executor never touches the store.

    class Executor(Protocol):
        def map(self, fn, items) -> Iterator[result]
        def close(self) -> None   # stop whatever still runs (an interrupted run), let go

`LocalExecutor` (in-process, sequential) is the default. `RayExecutor`
(`curious_bench.ray_executor`) runs cells on a Ray cluster; `ray` is imported only when asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

from curious_bench.core.errors import UserError
from curious_bench.core.registry import lookup


class Executor(Protocol):
    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """`fn(item)` for every item; yields results as they complete."""
        ...

    def close(self) -> None:
        """Stop the items still running and release the executor's resources."""
        ...


class LocalExecutor:
    """Runs items one after another in this process (the cells' own rich bars show epochs)."""

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        for item in items:
            yield fn(item)

    def close(self) -> None:
        pass  # nothing runs outside this process


def _local(address: str | None, **ray_options) -> Executor:
    if address is not None:
        raise UserError("--address is only for --executor ray")
    return LocalExecutor()


def _ray(address: str | None, **ray_options) -> Executor:
    from curious_bench.ray_executor import RayExecutor  # lazy: ray is an optional extra

    return RayExecutor(address or "auto", **ray_options)


EXECUTORS = {"local": _local, "ray": _ray}


def get_executor(name: str = "local", address: str | None = None, *, max_retries: int = 2,
                 num_cpus: float = 1, num_gpus: float = 0) -> Executor:
    """"local", or "ray": a `RayExecutor` on the cluster at `address` (default "auto": the
    cluster this machine joined) whose cells reserve `num_cpus`/`num_gpus` and are retried
    `max_retries` times. The one factory of `curious-bench run` and `scaling`."""
    return lookup("executor", name, EXECUTORS)(address, max_retries=max_retries,
                                                  num_cpus=num_cpus, num_gpus=num_gpus)
