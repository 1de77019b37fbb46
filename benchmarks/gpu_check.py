"""The GPU check: one short script that measures what the paper tier will cost on a device.

    python benchmarks/gpu_check.py --out leaderboard/benchmarks/gpu_check.json

Meant for the first time a GPU machine is within reach (about 5-8 minutes on one GPU, no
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

import argparse
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import train_throughput  # noqa: E402  (the training measurement, shared)

from curious_bench import provenance, tasks  # noqa: E402
from curious_bench.protocol import BUDGETS  # noqa: E402

PAPER = BUDGETS["paper"]


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="ModularFetch-4M-v2")
    p.add_argument("--env-batches", type=int, nargs="+", default=[1024, 4096, 16384])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 10])
    p.add_argument("--cycles", type=int, default=2, help="cycles per measured epoch")
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--tiny", action="store_true",
                   help="tiny sizes for a CPU smoke run (the test suite)")
    args = p.parse_args(argv)
    args.n_envs, args.updates, args.batch_size = PAPER.n_envs, PAPER.n_updates, PAPER.batch_size
    args.n_eval, args.repeats, args.agent = 20, 2, "curious"
    if args.tiny:
        args.env_batches, args.seeds, args.cycles = [8], [2], 1
        args.n_envs, args.updates, args.batch_size, args.n_eval, args.repeats = 2, 1, 16, 2, 1
    return args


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


def main(argv=None) -> dict:
    args = parse_args(argv)
    record = {"command": "python " + " ".join(["benchmarks/gpu_check.py", *sys.argv[1:]]),
              "args": {k: str(v) if isinstance(v, pathlib.Path) else v
                       for k, v in vars(args).items()},
              **train_throughput.environment(), "devices": [str(d) for d in jax.devices()],
              "env": [], "train": []}
    for batch in args.env_batches:
        record["env"].append(env_rate(args.task, batch))
        print(f"env batch {batch}: {record['env'][-1]['env_steps_per_s']:,.0f} env steps/s",
              flush=True)
        write(record, args.out)
    for n_seeds in args.seeds:
        result = train_throughput.measure(args, n_seeds)
        result["paper_cell_hours"] = paper_cell_hours(result, args.n_eval, args.cycles)
        result["peak_memory_bytes"] = provenance.peak_memory()
        record["train"].append(result)
        print(f"train {n_seeds} seed(s) at batch {args.batch_size}: "
              f"{result['env_steps_per_s']:,.0f} env steps/s, compile {result['compile_s']:.0f} s,"
              f" paper cell ~{result['paper_cell_hours']:.1f} h", flush=True)
        write(record, args.out)
    record["peak_memory_bytes"] = provenance.peak_memory()
    write(record, args.out)
    return record


if __name__ == "__main__":
    jnp.zeros(())  # initialise the backend before timing anything
    main()
