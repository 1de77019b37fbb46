"""SIGINT and SIGTERM as an exception in the main thread, and the sections they must not cut.

`raising()` makes both signals raise `Interrupted` while a command runs, so the store's and the
runner's cleanup run on the way up. Inside `deferred()` (a checkpoint and its history being
written) a signal is held and raised when the section ends, so no stop leaves half a
checkpoint. `wait(tree)` waits for JAX arrays in a way that lets a signal through at once: a
blocking wait holds Python's signal handlers until the whole jitted chunk has run.
`exit_now(code)` ends the process without the interpreter's teardown, which can crash while
XLA's, OpenBLAS's or the physics pool's native threads still run an interrupted chunk.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_POLL_S = 0.05


class Interrupted(BaseException):
    """SIGINT or SIGTERM, raised in the main thread. A BaseException, as KeyboardInterrupt is,
    so that no `except Exception` on the way up swallows it; `detail` is what the command had
    done (set by the command that knows it)."""

    def __init__(self, signum: int, detail: str = ""):
        super().__init__(signum, detail)
        self.signum, self.detail = signum, detail


_held: list[int] = []  # signals received inside deferred(), in order
_depth = 0


def _handler(signum, frame):
    if _depth:
        _held.append(signum)
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def raising():
    """SIGINT and SIGTERM raise `Interrupted` in this block (main thread only: Python delivers
    signals there; elsewhere the block changes nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred():
    """A signal received in this block is raised as `Interrupted` when the block ends."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if not _depth and _held:
            signum = _held[0]
            _held.clear()
            raise Interrupted(signum)


def wait(tree):
    """`jax.block_until_ready(tree)`, polling, so a signal is raised while it waits."""
    import jax  # here: the CLI imports this module before it needs JAX

    leaves = [x for x in jax.tree.leaves(tree) if isinstance(x, jax.Array)]
    while not all(x.is_ready() for x in leaves):
        time.sleep(_POLL_S)
    return jax.block_until_ready(tree)


def exit_now(code: int) -> None:
    """Flush the standard streams and end the process with `code`, skipping teardown."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)
