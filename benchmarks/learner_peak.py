"""How close the learner and the physics are to what this machine can do, in one process.

    python benchmarks/learner_peak.py --out leaderboard/benchmarks/learner_peak.json

Three measurements, each a ratio of two figures timed here, back to back:

  matmul    fp32 matmul throughput (FLOP/s) at the learner's own layer shapes: a minibatch of
            B rows through every Dense layer of the actor and the critic, forward and the two
            backward products, as one jitted program (the most a perfect update could reach)
  learner   one jitted DDPG update (`ddpg.update`: target, critic and actor losses, their
            gradients and two Adam steps) at batch B; its FLOPs are XLA's own count for the
            compiled program (`cost_analysis`), its FLOP/s that count over the measured time.
            Reported as a share of `matmul`.
  physics   env steps/s of the task's MJX step, vmapped at `--physics-batch` envs, against the
            MuJoCo C engine stepping the same MjModel on one core (an env step is n_substeps
            `mj_step` calls in both), and per core.

The learner's sample-updates/s (B / update time) is the figure the CPU tiers are sized with.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import mujoco

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from train_throughput import (  # noqa: E402  (shared: median of repeats after a warm-up)
    args_record,
    timed,
)

from curious_bench import cli, provenance, tasks  # noqa: E402
from curious_bench.baselines import ddpg, goal_layouts  # noqa: E402


@dataclasses.dataclass(frozen=True)
class Args:
    task: str = "ModularFetch-4M-v2"
    """the task id (its shapes; its physics, for a Fetch id)"""
    batch: int = 4864
    """minibatch rows per update"""
    physics_batch: int = 1024
    """vmapped envs for the MJX step"""
    c_steps: int = 2000
    """MuJoCo C env steps to time"""
    repeats: int = 5
    """timed calls per program (their median is kept)"""
    out: pathlib.Path | None = None
    """the JSON record to write"""

    def check(self) -> None:
        cli.check_at_least(1, batch=self.batch, physics_batch=self.physics_batch,
                           c_steps=self.c_steps, repeats=self.repeats)


def layer_shapes(input_size: int, action_size: int, hidden) -> list[tuple[int, int]]:
    """(in, out) of every Dense layer of the actor and the critic (whose input adds the
    action)."""
    actor = [input_size, *hidden, action_size]
    critic = [input_size + action_size, *hidden, 1]
    return [(a, b) for dims in (actor, critic) for a, b in zip(dims, dims[1:])]


def matmul_peak(shapes, batch: int, repeats: int) -> dict:
    """FLOP/s of the forward (x W) and both backward (g W^T, x^T g) matmuls of every layer."""
    key = jax.random.PRNGKey(0)
    xs = [jax.random.normal(key, (batch, a)) for a, _ in shapes]
    ws = [jax.random.normal(key, (a, b)) for a, b in shapes]
    gs = [jax.random.normal(key, (batch, b)) for _, b in shapes]

    @jax.jit
    def products(xs, ws, gs):
        return [(x @ w, g @ w.T, x.T @ g) for x, w, g in zip(xs, ws, gs)]

    flops = sum(3 * 2 * batch * a * b for a, b in shapes)
    seconds = timed(products, xs, ws, gs, repeats=repeats)
    return {"flops": flops, "seconds": seconds, "flops_per_s": flops / seconds}


def learner_update(env, batch: int, repeats: int) -> dict:
    hp = ddpg.ActorCriticConfig()
    compiled, learner, minibatch, flops = ddpg.compiled_update(env, batch, hp)
    seconds = timed(compiled, learner, minibatch, repeats=repeats)
    shapes = layer_shapes(goal_layouts.MODULAR.input_size(env.observation_size,
                                                          env.num_modules),
                          env.action_size, hp.hidden)
    return {"flops": flops, "seconds": seconds, "flops_per_s": flops / seconds,
            "sample_updates_per_s": batch / seconds, "layer_shapes": shapes}


def physics(env, batch: int, c_steps: int, repeats: int) -> dict:
    """MJX env steps/s at `batch` vmapped envs against MuJoCo C on the same model."""
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch))
    actions = jnp.zeros((batch, env.action_size))
    step = jax.jit(jax.vmap(env.step))
    mjx_s = timed(step, states, actions, repeats=repeats)
    model = env.mj_model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    substeps = env.config.physics.n_substeps
    start = time.perf_counter()
    for _ in range(c_steps * substeps):
        mujoco.mj_step(model, data)
    c_s = (time.perf_counter() - start) / c_steps
    cores = len(os.sched_getaffinity(0))
    mjx_rate = batch / mjx_s
    return {"batch": batch, "mjx_env_steps_per_s": mjx_rate,
            "mjx_env_steps_per_s_per_core": mjx_rate / cores,
            "c_env_steps_per_s_one_core": 1.0 / c_s, "n_substeps": substeps,
            "mjx_per_core_over_c": mjx_rate / cores * c_s}


def run(args: Args) -> dict:
    env = tasks.make(args.task)
    shapes = layer_shapes(goal_layouts.MODULAR.input_size(env.observation_size,
                                                          env.num_modules),
                          env.action_size, ddpg.ActorCriticConfig().hidden)
    record = {"command": "python benchmarks/learner_peak.py",
              "args": args_record(args),
              "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
              "device": provenance.device_description(), "versions": provenance.library_versions(),
              "cpu_cores": len(os.sched_getaffinity(0))}
    record["matmul"] = matmul_peak(shapes, args.batch, args.repeats)
    record["learner"] = learner_update(env, args.batch, args.repeats)
    record["learner_share_of_matmul"] = (record["learner"]["flops_per_s"]
                                         / record["matmul"]["flops_per_s"])
    if hasattr(env, "mj_model"):
        record["physics"] = physics(env, args.physics_batch, args.c_steps, args.repeats)
    m, lr = record["matmul"], record["learner"]
    print(f"matmul at the learner's shapes: {m['flops_per_s'] / 1e9:.1f} GFLOP/s; DDPG update "
          f"at batch {args.batch}: {lr['seconds'] * 1e3:.1f} ms, {lr['flops_per_s'] / 1e9:.1f} "
          f"GFLOP/s ({record['learner_share_of_matmul']:.0%} of matmul), "
          f"{lr['sample_updates_per_s']:.0f} sample-updates/s")
    if "physics" in record:
        p = record["physics"]
        print(f"physics: MJX {p['mjx_env_steps_per_s']:.0f} env steps/s at batch {p['batch']} "
              f"({p['mjx_env_steps_per_s_per_core']:.0f} per core), MuJoCo C "
              f"{p['c_env_steps_per_s_one_core']:.0f} on one core: MJX per core = "
              f"{p['mjx_per_core_over_c']:.2f} x C")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=2) + "\n")
    return record


def main(argv: list[str] | None = None) -> int:
    return cli.script_main(Args, run, argv, prog="benchmarks/learner_peak.py", description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
