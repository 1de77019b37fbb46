"""A learning curve on the Push(cube 0) task: evaluation success against env steps.

    python benchmarks/push_curve.py --out leaderboard/benchmarks/push_curve.json

Trains `--agent` (default muvfa-random) on a 1-cube Push-only task variant of the Modular Fetch
Arm (the current task version's physics and goal space, Push(cube 0) as the one module), one jitted
epoch at a time over `--seeds` vmapped seeds, and writes the record after every epoch (so a
stopped run keeps its curve). Evaluation is noise-free on `--n-eval` fresh goals per epoch.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import pathlib
import time

import jax
import numpy as np

from curious_bench import runner, tasks
from curious_bench.baselines import agents
from curious_bench.baselines import train as tr
from curious_bench.tasks import modules as mod

PUSH_TASK = tasks.TaskConfig(n_cubes=1, modules=(mod.Module(mod.Kind.PUSH, 0),))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--agent", default="muvfa-random")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--n-envs", type=int, default=8)
    p.add_argument("--cycles", type=int, default=10)
    p.add_argument("--updates", type=int, default=40)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--n-eval", type=int, default=20)
    p.add_argument("--out", type=pathlib.Path, required=True)
    args = p.parse_args(argv)
    config = tr.TrainConfig(n_envs=args.n_envs, n_epochs=args.epochs,
                            cycles_per_epoch=args.cycles, n_updates=args.updates,
                            batch_size=args.batch_size, buffer_episodes=20_000,
                            n_eval=args.n_eval)
    trainer = tr.make_train(tasks.make(PUSH_TASK), config, agents.get(args.agent))
    state = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), args.seeds))
    start = time.perf_counter()
    epoch = jax.jit(jax.vmap(lambda s: trainer.run(s, 1))).lower(state).compile()
    record = {"command": "python benchmarks/push_curve.py", "args": {
        k: str(v) if isinstance(v, pathlib.Path) else v for k, v in vars(args).items()},
        "task": "Push(cube 0), 1 cube, ModularFetch physics", "train_config": repr(config),
        "physics": dataclasses.asdict(PUSH_TASK.physics),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "device": runner.device_description(), "versions": runner.library_versions(),
        "compile_s": time.perf_counter() - start, "env_steps": [], "success": [], "wall_s": []}
    start = time.perf_counter()
    for _ in range(args.epochs):
        state, records = jax.block_until_ready(epoch(state))
        record["env_steps"].append(int(np.asarray(records["env_steps"])[0, 0]))
        record["success"].append(np.asarray(records["eval_success_mean"])[:, 0].tolist())
        record["wall_s"].append(time.perf_counter() - start)
        print(f"{record['env_steps'][-1]:>8} env steps/seed  success per seed "
              f"{np.round(record['success'][-1], 2)}  {record['wall_s'][-1]:.0f} s", flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
