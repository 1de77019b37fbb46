"""Training throughput of the whole jitted program: env steps/s with learning included.

    python benchmarks/train_throughput.py --out leaderboard/benchmarks/train_throughput.json

For each `--seeds` count S it compiles `jit(vmap(trainer.run(state, 1 epoch)))` over S seeds and
times it, then times three parts of the same epoch as separate jitted programs on the same state:

  physics   the epoch's exploration rollouts (env steps + policy inference + exploration noise)
  updates   the epoch's DDPG updates (HER sampling, losses, Adam, Polyak) on the filled buffer
  eval      the epoch's noise-free evaluation rollouts

`other` = full - physics - updates - eval (buffer writes, normaliser updates, selector, and the
overlap XLA finds when the parts are fused into one program; it can be negative). Compile time is
the trace + compile of the one-epoch program, with the persistent cache off.

The default budget is the paper's ratio (SPEC section 2): per cycle 19 workers x 2 rollouts = 38
episodes (1 900 env steps) and 100 DDPG updates at batch 256, i.e. 2 500 updates per 950
episodes; we use 2 cycles per epoch so a measurement takes seconds. Env steps/s counts training
env steps only (evaluation episodes are not counted, as in the paper's 15 M), divided by the
full epoch's wall time. The original code ran about 11 env steps/s per CPU core.

`--devices 1 2` measures each seed count on 1 and on 2 devices (`seed_sharding`: the seeds
split over XLA host devices on a CPU, padded to a multiple of the device count), in the same
process; the parts are timed on one device only.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import pathlib
import statistics
import sys
import time

import jax

from curious_bench import cli, provenance, tasks
from curious_bench.baselines import agents
from curious_bench.baselines import train as tr
from curious_bench.seed_sharding import SeedProgram, use_host_devices

ORIGINAL_STEPS_PER_CORE = 11.0


@dataclasses.dataclass(frozen=True)
class Args:
    task: str = "ModularFetch-4M-v2"
    """the task id"""
    agent: str = "muvfa-random"
    """the agent, a registered name"""
    seeds: tuple[int, ...] = (1, 4)
    """seed counts to measure, each vmapped in one program"""
    n_envs: int = 38
    """episodes per cycle (the paper's 19 workers x 2)"""
    cycles: int = 2
    """cycles per measured epoch"""
    updates: int = 100
    """DDPG updates per cycle"""
    batch_size: int = 256
    """rows per update"""
    n_eval: int = 20
    """evaluation rollouts per epoch"""
    repeats: int = 3
    """timed calls per program (their median is kept)"""
    devices: tuple[int, ...] = (1,)
    """device counts to spread each seed count over"""
    out: pathlib.Path | None = None
    """the JSON record to write (rewritten after every measurement)"""

    def check(self) -> None:
        cli.check_at_least(1, n_envs=self.n_envs, cycles=self.cycles, updates=self.updates,
                           batch_size=self.batch_size, n_eval=self.n_eval,
                           repeats=self.repeats, seeds=min(self.seeds, default=0),
                           devices=min(self.devices, default=0))

    def train_config(self) -> tr.TrainConfig:
        """One measured epoch; the buffer holds four epochs' episodes (at least 64)."""
        return tr.TrainConfig(n_envs=self.n_envs, n_epochs=1, cycles_per_epoch=self.cycles,
                              n_updates=self.updates, batch_size=self.batch_size,
                              buffer_episodes=max(4 * self.n_envs * self.cycles, 64),
                              n_eval=self.n_eval)


def args_record(args) -> dict:
    """A typed config as JSON-ready data for a record (paths as strings)."""
    return {k: (str(v) if isinstance(v, pathlib.Path) else v)
            for k, v in dataclasses.asdict(args).items()}


def timed(fn, *args, repeats: int) -> float:
    """Median wall time of `repeats` calls, after one untimed warm-up call."""
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def part_programs(trainer: tr.Trainer):
    """One epoch's physics, updates and evaluation as separate vmapped programs."""
    env, config, agent = trainer.env, trainer.config, trainer.agent

    def physics(state: tr.TrainState):
        def one_cycle(key, _):
            key, module_key, collect_key = jax.random.split(key, 3)
            modules = jax.random.randint(module_key, (config.n_envs,), 0, env.num_modules)
            episodes, success = tr.rollouts(env, state.learner, trainer.learner, collect_key,
                                            modules, noisy=True)
            return key, (episodes.obs.sum(), success.mean())
        return jax.lax.scan(one_cycle, state.key, None, config.cycles_per_epoch)[1]

    def updates(state: tr.TrainState):
        probs = trainer.selector.probs(state.selector)

        def one_cycle(learner, key):
            return tr.learn(learner, state.buffer, env, config, agent, key, probs, trainer.learner)
        keys = jax.random.split(state.key, config.cycles_per_epoch)
        return jax.lax.scan(one_cycle, state.learner, keys)

    def evaluation(state: tr.TrainState):
        return tr.evaluate(env, state.learner, config, trainer.learner, state.key)

    return {name: jax.jit(jax.vmap(fn)) for name, fn in
            (("physics", physics), ("updates", updates), ("eval", evaluation))}


def measure(args: Args, n_seeds: int, n_devices: int = 1) -> dict:
    env = tasks.make(args.task)
    config = args.train_config()
    trainer = tr.make_train(env, config, agents.get(args.agent))
    state = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), n_seeds))
    start = time.perf_counter()
    epoch = SeedProgram(lambda s: trainer.run(s, 1), n_seeds, n_devices).compile(state)
    compile_s = time.perf_counter() - start
    state, _ = jax.block_until_ready(epoch(state))  # fills the buffer before parts are timed
    full_s = timed(lambda s: epoch(s)[1], state, repeats=args.repeats)
    parts = {name: timed(fn, state, repeats=args.repeats)
             for name, fn in part_programs(trainer).items()} if n_devices == 1 else {}
    steps = n_seeds * trainer.episodes_per_epoch * env.config.episode_length
    cores = len(os.sched_getaffinity(0))
    rate = steps / full_s
    return {
        "seeds": n_seeds, "devices": epoch.n_devices, "padded_seeds": n_seeds + epoch.pad,
        "env_steps_per_epoch": steps, "epoch_s": full_s,
        "compile_s": compile_s, "env_steps_per_s": rate, "env_steps_per_s_per_core": rate / cores,
        "vs_original_per_core": rate / cores / ORIGINAL_STEPS_PER_CORE,
        "updates_per_s": n_seeds * config.cycles_per_epoch * config.n_updates / full_s,
        "part_s": parts,
        "share": {**{k: v / full_s for k, v in parts.items()},
                  "other": 1.0 - sum(parts.values()) / full_s} if parts else {},
    }


def environment() -> dict:
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "device": provenance.device_description(),
        "cpu_cores": len(os.sched_getaffinity(0)),
        "versions": provenance.library_versions(),
    }


def run(args: Args) -> dict:
    if max(args.devices) > 1:  # before JAX's backend starts
        use_host_devices(max(args.devices))
    record = {"command": "python benchmarks/train_throughput.py", "args": args_record(args),
              **environment(), "results": []}
    for n_seeds, n_devices in [(s, d) for s in args.seeds for d in args.devices]:
        result = measure(args, n_seeds, n_devices)
        record["results"].append(result)
        share = ", ".join(f"{k} {v:.0%}" for k, v in result["share"].items())
        print(f"{n_seeds} seed(s) on {result['devices']} device(s): "
              f"{result['env_steps_per_s']:.0f} env steps/s "
              f"({result['vs_original_per_core']:.0f}x the original per core), "
              f"{result['updates_per_s']:.0f} updates/s, compile {result['compile_s']:.0f} s; "
              f"{share}", flush=True)
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(record, indent=2) + "\n")
    return record


def main(argv: list[str] | None = None) -> int:
    return cli.script_main(Args, run, argv, prog="benchmarks/train_throughput.py",
                           description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
