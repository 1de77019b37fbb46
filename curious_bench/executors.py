"""Where cells run. An executor maps a picklable one-argument function over items and yields
the results as they complete (in any order); the driver (`runner.run_cells`) writes each one to
the store as it arrives, so an executor never touches the store.

    class Executor(Protocol):
        def map(self, fn, items) -> Iterator[result]

`LocalExecutor` (in-process, sequential) is the default. `RayExecutor`
(`curious_bench.ray_executor`) runs cells on a Ray cluster; `ray` is imported only when asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

from curious_bench.errors import UserError
from curious_bench.registry import lookup


class Executor(Protocol):
    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """`fn(item)` for every item; yields results as they complete."""
        ...


class LocalExecutor:
    """Runs items one after another in this process (the cells' own rich bars show epochs)."""

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        for item in items:
            yield fn(item)


def _local(address: str | None) -> Executor:
    if address is not None:
        raise UserError("--address is only for --executor ray")
    return LocalExecutor()


def _ray(address: str | None) -> Executor:
    from curious_bench.ray_executor import RayExecutor  # lazy: ray is an optional extra

    return RayExecutor(address)


EXECUTORS = {"local": _local, "ray": _ray}


def get_executor(name: str = "local", address: str | None = None) -> Executor:
    """"local" or "ray" (`address`: the Ray cluster's address, passed to `RayExecutor`)."""
    return lookup("executor", name, EXECUTORS)(address)
