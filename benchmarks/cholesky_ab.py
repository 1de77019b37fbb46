"""A/B of the env step with the batch-safe Cholesky (default) against raw batched LAPACK.

Both variants run in this one process at the same batch (default 64, below the size at which raw
batched LAPACK can deadlock on 2 cores), alternating, so machine noise hits both alike.

    python benchmarks/cholesky_ab.py --batch 64 --rounds 3
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
import time

import jax

from curious_bench import cli, tasks
from curious_bench.core.errors import UserError
from curious_bench.tasks import fetch_arm


def make_runner(task_id: str, batch: int, steps_per_dispatch: int, raw_lapack: bool):
    original = fetch_arm.linalg.small_cholesky
    if raw_lapack:  # read at trace time, so patch only while this variant is traced
        fetch_arm.linalg.small_cholesky = contextlib.nullcontext
    try:
        env = tasks.make(task_id)

        def run(state, key):
            def body(s, k):
                actions = jax.random.uniform(k, (batch, 4), minval=-1.0, maxval=1.0)
                return jax.vmap(env.step)(s, actions), None

            return jax.lax.scan(body, state, jax.random.split(key, steps_per_dispatch))[0]

        state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch))
        run = jax.jit(run)
        state = jax.block_until_ready(run(state, jax.random.PRNGKey(1)))  # compile + warm up
    finally:
        fetch_arm.linalg.small_cholesky = original
    return run, state


@dataclasses.dataclass(frozen=True)
class Args:
    task: str = "ModularFetch-4M-v2"
    """the task id whose env step is timed"""
    batch: int = 64
    """vmapped envs (at most 64: above, raw batched LAPACK can deadlock on 2 cores)"""
    dispatches: int = 5
    """jitted calls per timed round and variant"""
    steps_per_dispatch: int = 10
    """env steps scanned inside one call"""
    rounds: int = 3
    """timed rounds, the two variants alternating"""

    def check(self) -> None:
        if self.batch > 64:
            raise UserError("--batch above 64 risks the batched-LAPACK deadlock this script "
                            "compares")
        cli.check_at_least(1, batch=self.batch, dispatches=self.dispatches,
                           steps_per_dispatch=self.steps_per_dispatch, rounds=self.rounds)


def run(args: Args) -> None:
    variants = {name: make_runner(args.task, args.batch, args.steps_per_dispatch, raw)
                for name, raw in (("batch_safe", False), ("raw_lapack", True))}
    rates: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name, (run, state) in variants.items():
            start = time.perf_counter()
            for i in range(args.dispatches):
                state = run(state, jax.random.PRNGKey(i))
            jax.block_until_ready(state)
            elapsed = time.perf_counter() - start
            rates[name].append(args.dispatches * args.steps_per_dispatch * args.batch / elapsed)
            print(f"{name}: {rates[name][-1]:,.0f} env steps/s", flush=True)
    best = {name: max(r) for name, r in rates.items()}
    print(json.dumps({"env_steps_per_s": rates, "ratio_batch_safe_to_raw":
                      best["batch_safe"] / best["raw_lapack"], "device": str(jax.devices()[0]),
                      "jax": jax.__version__}))


def main(argv: list[str] | None = None) -> int:
    return cli.script_main(Args, run, argv, prog="benchmarks/cholesky_ab.py", description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
