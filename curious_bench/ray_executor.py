"""Run trial cells as Ray tasks, on one machine or on a Ray cluster (the optional `ray` extra).

`RayExecutor(address).map(fn, items)` sends each item to `fn` as one Ray task and yields results
in the order they complete (`ray.wait`), so the driver (`runner.run_cells`) writes each one into
the one results store as it arrives. The store never leaves the driver: tasks return picklable
results and touch no shared state, and the driver's skip logic means finished cells are never
sent again. A task whose worker raises or dies is retried up to `max_retries` times, except for
a `UserError` (bad input fails the same way every time): it comes back as a value and is raised
on the driver at once. A retried cell resumes from its latest checkpoint under the work
directory (which must be a path every node can reach, e.g. a shared file system, for that resume
to find it). When a task fails for good, the results that had already finished are yielded
first, so the driver stores them before the error reaches it.

Resources, one task per cell: `num_cpus` (default 1) and `num_gpus` (default 0) are the Ray
resources each task reserves, so a node runs at most cores / num_cpus cells at a time. XLA's CPU
backend sizes its own thread pool from the node's cores, not from `num_cpus`: on a CPU-only node,
set `num_cpus` to the cores one cell should have (e.g. all of them for a few big cells) rather
than packing many cells onto few cores. With `num_gpus=1` Ray sets `CUDA_VISIBLE_DEVICES`, so
each cell sees one whole card; with a fraction (0.5: two cells per card) the workers get
`XLA_PYTHON_CLIENT_PREALLOCATE=false`, since JAX would otherwise grab 75 % of the card per process.

Security: a Ray cluster runs any code that a client connected to it sends. Keep the head and
its workers on a trusted network (or behind a firewall/VPN) and never expose the head's ports
(6379, 8265, 10001) to the internet. Ray's token authentication (`RAY_AUTH_MODE=token`, Ray >=
2.52) does not encrypt traffic. The tests bind everything to 127.0.0.1.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from typing import Any, Callable, Iterable, Iterator

from curious_bench.baselines.agents import PLUGIN_ENV
from curious_bench.core.errors import UserError
from curious_bench.runtime import JAX_CACHE_ENV

INSTALL_HINT = "the Ray executor needs Ray: pip install 'curious-bench[ray]'"
CACHE_ENV = JAX_CACHE_ENV  # forwarded to workers (runtime.enable_compile_cache reads it)
# Forwarded from the driver's environment: the compile cache, and agent modules to import (a
# worker must register the same plugin agents as the driver to build the cells it gets).
FORWARDED_ENV = (CACHE_ENV, PLUGIN_ENV)
LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"  # "0": Ray keeps a 127.0.0.1 node address


def import_ray():
    """`ray`, or an ImportError whose one line says how to install it."""
    try:
        import ray
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    return ray


@dataclasses.dataclass(frozen=True)
class NotRetried:
    """A task's `UserError`, returned rather than raised so that Ray does not retry it."""

    error: UserError


def call_in_worker(fn: Callable[[Any], Any], item: Any) -> Any:
    """What each Ray task runs: enable JAX's persistent compile cache (as the CLI does, so a
    node compiles each cell's program once, not once per retry or rerun), then `fn(item)`."""
    from curious_bench.runtime import enable_compile_cache

    enable_compile_cache()
    try:
        return fn(item)
    except UserError as e:  # deterministic: a retry would fail the same way
        return NotRetried(e)


def worker_env(num_gpus: float) -> dict[str, str]:
    """Environment variables every worker of this executor gets."""
    env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
    if 0 < num_gpus < 1:  # several cells share one card: no process may preallocate most of it
        env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    return env


def merge_runtime_env(runtime_env: dict | None, env: dict[str, str]) -> dict:
    """The caller's Ray `runtime_env` with `env` added to its "env_vars"; where both set a
    variable, the caller's value wins (it was asked for explicitly)."""
    merged = dict(runtime_env or {})
    env_vars = {**env, **merged.get("env_vars", {})}
    if env_vars:
        merged["env_vars"] = env_vars
    return merged


def _value(ray, ref) -> Any:
    """A finished task's result; its error (raised, or a returned `NotRetried`) is raised."""
    value = ray.get(ref)
    if isinstance(value, NotRetried):
        raise value.error
    return value


def _finished_values(ray, refs: list) -> tuple[list, list]:
    """(values of the tasks among `refs` that have already succeeded, refs not finished)."""
    ready, rest = ray.wait(refs, num_returns=len(refs), timeout=0) if refs else ([], [])
    values = []
    for ref in ready:
        try:
            values.append(_value(ray, ref))
        except Exception:  # noqa: BLE001 - the first failure is the one reported
            pass
    return values, rest


def as_completed(ray, refs: list) -> Iterator[Any]:
    """Yield each task's result as it finishes. When one fails for good, the results that had
    already finished are yielded first, then its error is raised; the tasks still pending are
    cancelled then, and when the caller stops iterating (an interrupted run closes this
    generator). Cancelling forces: a worker inside a jitted chunk would not see Ray's
    KeyboardInterrupt until the chunk ends; killed, its cell resumes from its last checkpoint."""
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                value = _value(ray, done[0])
            except Exception:
                finished, pending = _finished_values(ray, pending)
                yield from finished
                raise
            yield value
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def init_kwargs(address: str) -> dict[str, Any]:
    """`ray.init` arguments: "local" starts a one-machine cluster bound to 127.0.0.1."""
    if address == "local":
        return dict(address="local", _node_ip_address="127.0.0.1", include_dashboard=False)
    if not address:
        raise UserError("the Ray executor needs --address: auto, HOST:PORT or local")
    return dict(address=address)


def bind_loopback() -> None:
    """Make a cluster started here listen on 127.0.0.1 only. Ray replaces a 127.0.0.1 node
    address by the host's reachable IP unless multi-node clusters are off: this variable, read
    when `ray` is imported (so its constant is updated too if `ray` already is) and inherited by
    the GCS, raylet and workers. `RayExecutor` checks the address it got."""
    os.environ[LOOPBACK_ENV] = "0"
    constants = sys.modules.get("ray._private.ray_constants")
    if constants is not None and hasattr(constants, "ENABLE_RAY_CLUSTER"):
        constants.ENABLE_RAY_CLUSTER = False


def is_loopback(address: str) -> bool:
    """"local", or a head on this machine's loopback ("127.0.0.1:6379", "localhost:6379")."""
    return address == "local" or address.rsplit(":", 1)[0] in ("127.0.0.1", "localhost")


def check_loopback(ray) -> None:
    address = ray.get_runtime_context().gcs_address
    if not address.startswith("127.0.0.1:"):
        ray.shutdown()
        raise RuntimeError(f"the local Ray cluster listens on {address}, not on 127.0.0.1")


class RayExecutor:
    """Executor (see `curious_bench.executors`) that runs each item as a Ray task.

    address: "auto" (the cluster this machine belongs to, `ray start` ran here), "HOST:PORT" (the
    head's GCS address), or "local" (start a private cluster on this machine, on 127.0.0.1).
    """

    def __init__(self, address: str, max_retries: int = 2, num_cpus: float = 1,
                 num_gpus: float = 0, runtime_env: dict | None = None):
        if max_retries < 0:
            raise UserError(f"max_retries must be >= 0, got {max_retries}")
        if num_cpus < 0 or num_gpus < 0:
            raise UserError(f"num_cpus and num_gpus must be >= 0, got {num_cpus}, {num_gpus}")
        kwargs = init_kwargs(address)
        if is_loopback(address):
            bind_loopback()  # before `ray` is imported
        self.ray = import_ray()
        self.address, self.max_retries = address, max_retries
        self.num_cpus, self.num_gpus = num_cpus, num_gpus
        self.runtime_env = merge_runtime_env(runtime_env, worker_env(num_gpus))
        self._owns_ray = not self.ray.is_initialized()
        if self._owns_ray:
            # Whoever reaches a Ray cluster can run code on it: trusted networks only.
            self.ray.init(**kwargs, log_to_driver=False)
            if is_loopback(address):
                check_loopback(self.ray)
        self._task = self.ray.remote(call_in_worker).options(
            max_retries=max_retries, retry_exceptions=True, num_cpus=num_cpus,
            num_gpus=num_gpus, runtime_env=self.runtime_env or None)

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """Submit every item at once (Ray queues what the cluster cannot run yet); yield each
        result as soon as its task finishes (see `as_completed`: a task that still fails after
        its retries raises here, after every result that had finished)."""
        fn_ref = self.ray.put(fn)
        yield from as_completed(self.ray, [self._task.remote(fn_ref, item) for item in items])

    def close(self) -> None:
        """Disconnect from the cluster if this executor connected (a cluster it joined stays)."""
        if self._owns_ray and self.ray.is_initialized():
            self.ray.shutdown()

    def __enter__(self) -> "RayExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
