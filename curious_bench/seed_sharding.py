"""A cell's seeds spread over the available devices: host devices on a CPU, GPUs where several.

The seeds of a cell are independent programs vmapped into one; `SeedProgram` cuts that seed
axis into one equal share per device and runs the same compiled program on each share at once.
A seed count that does not divide by the device count is padded by repeating the last seed
(its extra copies are computed and dropped). Inputs and outputs live on the first device, as
with one device, so checkpoints, records and resumes do not depend on how many devices trained
them. Each share trains bitwise as one device running that share (tests/test_seed_sharding.py).

XLA:CPU's floats depend on the vmap width (the number of seeds in one program), not on the
other seeds' values: on the stand-in, widths 1, 2, 3-4 and 5+ give four different learner
results. So 5 seeds over 2 devices (shares of 3) are not bitwise the 5-wide one-device run;
they are a run of the same trials with other rounding, as on another device kind.

On a CPU, JAX sees one device unless XLA is told otherwise before its backend starts:
`use_host_devices(n)` sets `--xla_force_host_platform_device_count` (`curious-bench run` does it
for every core, `--host-devices 1` opts out).
"""

from __future__ import annotations

import os
from typing import Callable

import jax
import jax.numpy as jnp

DEVICE_FLAG = "--xla_force_host_platform_device_count"


def use_host_devices(n: int) -> None:
    """Ask XLA for `n` CPU devices. Only takes effect before JAX's backend starts (the first
    computation or device query); any earlier device-count flag is replaced."""
    if n < 1:
        raise ValueError(f"host devices must be >= 1, got {n}")
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(DEVICE_FLAG)]
    os.environ["XLA_FLAGS"] = " ".join(flags + [f"{DEVICE_FLAG}={n}"])


def request_host_devices(n: int) -> None:
    """`use_host_devices(n)` for a command about to train, then check that JAX has them: a
    one-line UserError if its CPU backend had started with fewer."""
    from curious_bench.core.errors import UserError

    if n < 1:
        raise UserError(f"--host-devices must be >= 1, got {n}")
    if n == 1:
        return
    use_host_devices(n)
    if jax.default_backend() == "cpu" and len(jax.devices()) < n:
        raise UserError(f"--host-devices {n}: JAX's CPU backend had already started with "
                        f"{len(jax.devices())} device(s); start a fresh process")


def _pad(tree, pad: int):
    return jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), tree)


class SeedProgram:
    """`jit(vmap(fn))` over a leading seed axis of `n_seeds`, spread over up to `max_devices`
    of `jax.devices()` (all by default). `compile(example)` compiles (and can be timed);
    calling it runs.

    The seeds are cut into equal shares, one per device, and every device runs the *same*
    compiled program on its share (JAX dispatches it asynchronously, so the devices run at
    once). Not `shard_map`/`pmap`: XLA compiles a partitioned program differently (other
    fusions), so its floats would differ from the one-device program's; this way a share's
    results are bitwise those of one device running that share.
    """

    def __init__(self, fn: Callable, n_seeds: int, max_devices: int | None = None):
        devices = jax.devices()[:max_devices]
        self.n_seeds = n_seeds
        self.devices = devices[:max(1, min(len(devices), n_seeds))]
        self.n_devices = len(self.devices)
        self.share = -(-n_seeds // self.n_devices)  # seeds per device, rounded up
        self.pad = self.share * self.n_devices - n_seeds
        self._jitted, self._compiled = jax.jit(jax.vmap(fn)), None

    def _shares(self, tree) -> list:
        tree = _pad(tree, self.pad) if self.pad else tree
        w = self.share
        return [jax.device_put(jax.tree.map(lambda x, i=i: x[i * w:(i + 1) * w], tree), d)
                for i, d in enumerate(self.devices)]

    def compile(self, example) -> "SeedProgram":
        """Compile for the share shape (one program: every device reuses it)."""
        self._compiled = self._jitted.lower(self._shares(example)[0]).compile()
        return self

    def __call__(self, tree):
        if self.n_devices == 1:  # the executable compile() built: no second compile
            return (self._compiled or self.compile(tree)._compiled)(tree)
        outs = [self._jitted(share) for share in self._shares(tree)]  # dispatched at once
        home = self.devices[0]
        return jax.tree.map(lambda *xs: jnp.concatenate([jax.device_put(x, home) for x in xs])
                            [:self.n_seeds], *outs)
