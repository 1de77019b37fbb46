"""The GPU check: one short script that measures what the paper tier will cost on a device.

    python benchmarks/gpu_check.py --out leaderboard/benchmarks/gpu_check.json

Meant for the first time a GPU machine is within reach (sized for a short device lease, no
network); it also runs on a CPU, and the test suite runs it at a tiny size (`--tiny`). It
records, in one JSON file written after every measurement (so a timed-out run keeps what it
had):

  env        jit(vmap(env.step)) env steps/s at batches 1 024 .. 16 384 (random actions, 50
             steps per call inside lax.scan), with each batch's compile time
  train      training env steps/s at the paper's ratio (38 episodes and 100 updates per cycle) at
             the paper's per-update batch of 4 864, for 1 and 10 vmapped seeds, with the split
             into physics / updates / evaluation (benchmarks/train_throughput.py), compile time
  memory     the device's peak bytes in use (the process's peak RSS on a CPU)
  projection the wall time of one `paper` cell (10 seeds, 316 epochs of 25 cycles, 95
             evaluation rollouts per epoch) from the 10-seed measurement
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import train_throughput  # noqa: E402  (the training measurement, shared)

from curious_bench import cli, provenance, tasks  # noqa: E402
from curious_bench.protocol import BUDGETS  # noqa: E402

PAPER = BUDGETS["paper"]


@dataclasses.dataclass(frozen=True)
class Args:
    out: pathlib.Path
    """the JSON record (rewritten after every measurement)"""
    task: str = "ModularFetch-4M-v2"
    """the task id"""
    env_batches: tuple[int, ...] = (1024, 4096, 16384)
    """vmapped env batches to time the env step at"""
    seeds: tuple[int, ...] = (1, 10)
    """seed counts to time training at"""
    cycles: int = 2
    """cycles per measured epoch"""
    tiny: bool = False
    """tiny sizes for a CPU smoke run (the test suite)"""

    def check(self) -> None:
        cli.check_at_least(1, cycles=self.cycles, env_batches=min(self.env_batches, default=0),
                           seeds=min(self.seeds, default=0))

    def sized(self) -> "Args":
        """The sizes measured: `--tiny`'s, or as given."""
        return dataclasses.replace(self, env_batches=(8,), seeds=(2,), cycles=1) \
            if self.tiny else self

    def training(self) -> train_throughput.Args:
        """The training measurement: the paper's ratio and batch (`--tiny`: tiny ones)."""
        if self.tiny:
            return train_throughput.Args(task=self.task, agent="curious", n_envs=2, cycles=1,
                                         updates=1, batch_size=16, n_eval=2, repeats=1)
        return train_throughput.Args(task=self.task, agent="curious", n_envs=PAPER.n_envs,
                                     cycles=self.cycles, updates=PAPER.n_updates,
                                     batch_size=PAPER.batch_size, n_eval=20, repeats=2)


def env_rate(task: str, batch: int, steps: int = 50) -> dict:
    """Env steps/s of `steps` vmapped env steps per call (random actions), and compile time."""
    env = tasks.make(task)

    def run(state, key):
        def body(s, k):
            action = jax.random.uniform(k, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(s, action), None
        return jax.lax.scan(body, state, jax.random.split(key, steps))[0]

    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), batch))
    start = time.perf_counter()
    program = jax.jit(run).lower(state, jax.random.key(1)).compile()
    compile_s = time.perf_counter() - start
    state = jax.block_until_ready(program(state, jax.random.key(2)))  # warm-up
    start = time.perf_counter()
    jax.block_until_ready(program(state, jax.random.key(3)))
    elapsed = time.perf_counter() - start
    return {"batch": batch, "env_steps_per_s": batch * steps / elapsed, "compile_s": compile_s}


def paper_cell_hours(train: dict, n_eval: int, cycles: int) -> float:
    """One paper cell (the measured seeds, 316 epochs of 25 cycles, 95 eval rollouts per epoch)
    from a measured epoch of `cycles` cycles and `n_eval` eval rollouts."""
    eval_s = train["part_s"]["eval"]
    cycles_s = max(train["epoch_s"] - eval_s, 0.0)
    epoch = cycles_s * PAPER.cycles_per_epoch / cycles + eval_s * PAPER.n_eval / n_eval
    return epoch * PAPER.n_epochs / 3600


def write(record: dict, out: pathlib.Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    tmp.replace(out)


def run(args: Args) -> dict:
    args, training = args.sized(), args.training()
    record = {"command": "python " + " ".join(["benchmarks/gpu_check.py", *sys.argv[1:]]),
              "args": train_throughput.args_record(args),
              "train_args": train_throughput.args_record(training),
              **train_throughput.environment(), "devices": [str(d) for d in jax.devices()],
              "env": [], "train": []}
    for batch in args.env_batches:
        record["env"].append(env_rate(args.task, batch))
        print(f"env batch {batch}: {record['env'][-1]['env_steps_per_s']:,.0f} env steps/s",
              flush=True)
        write(record, args.out)
    for n_seeds in args.seeds:
        result = train_throughput.measure(training, n_seeds)
        result["paper_cell_hours"] = paper_cell_hours(result, training.n_eval, training.cycles)
        result["peak_memory_bytes"] = provenance.peak_memory()
        record["train"].append(result)
        print(f"train {n_seeds} seed(s) at batch {training.batch_size}: "
              f"{result['env_steps_per_s']:,.0f} env steps/s, compile {result['compile_s']:.0f} s,"
              f" paper cell ~{result['paper_cell_hours']:.1f} h", flush=True)
        write(record, args.out)
    record["peak_memory_bytes"] = provenance.peak_memory()
    write(record, args.out)
    return record


def main(argv: list[str] | None = None) -> int:
    return cli.script_main(Args, run, argv, prog="benchmarks/gpu_check.py", description=__doc__)


if __name__ == "__main__":
    jnp.zeros(())  # initialise the backend before timing anything
    sys.exit(main())
