"""The two physics backends side by side, in one process (ratios are only taken in one run).

    python benchmarks/physics_backends.py --out leaderboard/benchmarks/physics_backends.json

  env step  us per env step of the env's jitted, vmapped `step` (50 steps in one `lax.scan`,
            random actions, from the env's reset states) on each backend, and of a bare
            `mujoco.batch.Batch` loop over the same model, controls and substeps, at develop's
            batch (4 seeds x 16 envs on R2P4D) and at allocation's (5 seeds x 256 envs on
            1A15D).
  epoch     seconds of one training epoch of a develop v1 cell (curious, seeds 0-3) and of an
            allocation cell (curious, seeds 0-4) on each backend: the runner's program, timed
            on its second call (compile excluded; the first call is untimed).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pathlib
import time

import jax
import numpy as np
import tyro
from mujoco import batch as mj_batch

from curious_bench import protocol as proto
from curious_bench import tasks
from curious_bench.baselines import train
from curious_bench.provenance import device_description, library_versions
from curious_bench.tasks import physics

STEPS = 50


@dataclasses.dataclass
class Args:
    out: pathlib.Path = pathlib.Path("leaderboard/benchmarks/physics_backends.json")
    repeats: int = 3  # env-step timings: the median of this many calls after a warm-up
    epochs: bool = True  # also time one epoch of a develop and an allocation cell


def env_step_us(env, n: int, repeats: int) -> float:
    """us per env step of `env.step` vmapped over `n` envs, 50 steps per call."""
    keys = jax.random.split(jax.random.key(0), n)
    actions = jax.random.uniform(jax.random.key(1), (STEPS, n, env.action_size), minval=-1,
                                 maxval=1)
    first = jax.jit(jax.vmap(env.reset))(keys)

    @jax.jit
    def run(state, actions):
        return jax.lax.scan(lambda s, a: (jax.vmap(env.step)(s, a), None), state, actions)[0]

    return _median(lambda: run(first, actions).obs, repeats) / (STEPS * n) * 1e6


def bare_batch_us(env, n: int, repeats: int) -> float:
    """us per env step of a `Batch` loop: the same substeps under constant controls."""
    b = mj_batch.Batch(env.mj_model, n, physics.default_threads())
    ctrl = np.random.default_rng(0).uniform(-0.05, 0.05, (STEPS, n, env.mj_model.nu))

    def run():
        b.reset()
        for u in ctrl:
            b.bind("ctrl")[:] = u
            b.step(nstep=env.n_substeps)

    return _median(run, repeats) / (STEPS * n) * 1e6


def _median(fn, repeats: int) -> float:
    jax.block_until_ready(fn())
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def epoch_seconds(protocol: str, version: int, seeds: tuple[int, ...], backend: str) -> dict:
    """One epoch of the protocol's curious cell on `backend`: compile and run seconds."""
    cell = proto.get_protocol(protocol, version).cells(agents=("curious",), seeds=seeds,
                                                       backend=backend)[0]
    trainer = train.make_train(cell.make_env(), cell.train, cell.agent, cell.perturbation)
    state = jax.jit(jax.vmap(trainer.init))(jax.vmap(jax.random.key)(np.asarray(seeds)))
    start = time.perf_counter()
    program = jax.jit(jax.vmap(lambda s: trainer.run(s, 1))).lower(state).compile()
    compile_s = time.perf_counter() - start
    state, _ = jax.block_until_ready(program(state))
    start = time.perf_counter()
    jax.block_until_ready(program(state))
    seconds = time.perf_counter() - start
    env_steps = trainer.episodes_per_epoch * trainer.env.config.episode_length * len(seeds)
    return {"compile_s": round(compile_s, 1), "epoch_s": round(seconds, 2),
            "us_per_seed_env_step": round(seconds / env_steps * 1e6, 1)}


# name: (task, envs, seeds, the protocol version whose epoch is timed: the one its records ran)
SETTINGS = {"develop": ("ModularFetch-R2P4D-v2", 4 * 16, (0, 1, 2, 3), 1),
            "allocation": ("ModularFetch-1A15D-v2", 5 * 256, (0, 1, 2, 3, 4), 2)}


def main(args: Args) -> dict:
    record = {"command": "python benchmarks/physics_backends.py --out " + str(args.out),
              "date": datetime.date.today().isoformat(), "device": device_description(),
              "physics_threads": physics.default_threads(), "versions": library_versions(),
              "env_step_us": {}, "epoch": {}}
    for name, (task, n, seeds, _) in SETTINGS.items():
        row = {"task": task, "envs": n}
        for backend in physics.BACKENDS:
            row[backend] = round(env_step_us(tasks.make(task, backend), n, args.repeats), 1)
        row["bare_batch"] = round(bare_batch_us(tasks.make(task, "c"), n, args.repeats), 1)
        row["c_share_of_bare_rate"] = round(row["bare_batch"] / row["c"], 2)
        row["mjx_over_c"] = round(row["mjx"] / row["c"], 2)
        record["env_step_us"][name] = row
        print(name, row, flush=True)
    if args.epochs:
        for name, (task, _, seeds, version) in SETTINGS.items():
            row = {"task": task, "seeds": list(seeds), "agent": "curious"}
            for backend in physics.BACKENDS:
                row[backend] = epoch_seconds(name, version, seeds, backend)
                print(name, backend, row[backend], flush=True)
            row["mjx_over_c"] = round(row["mjx"]["epoch_s"] / row["c"]["epoch_s"], 2)
            record["epoch"][name] = row
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    return record


if __name__ == "__main__":
    main(tyro.cli(Args))
