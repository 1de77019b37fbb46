"""How long the two physics backends agree: the same reset states and actions on MJX (float32)
and on MuJoCo's C engine (float64), per control step.

    python benchmarks/physics_agreement.py --out leaderboard/benchmarks/physics_agreement.json

Per step, over `--envs` envs of `--task` under uniform random actions: the largest difference
of any module outcome (gripper and cube positions, metres), and the share of envs whose
outcomes still agree to within `--tol`. Contact is chaotic, so envs part one by one, each at its
first finger-cube or cube-cube contact; free motion agrees to float32 rounding throughout.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pathlib

import jax
import numpy as np
import tyro

from curious_bench import tasks
from curious_bench.provenance import device_description, library_versions


@dataclasses.dataclass
class Args:
    out: pathlib.Path = pathlib.Path("leaderboard/benchmarks/physics_agreement.json")
    task: str = "ModularFetch-R2P4D-v2"
    envs: int = 64
    steps: int = 50
    tol: float = 1e-3  # metres


def outcomes(env, n: int, steps: int) -> np.ndarray:
    """(steps + 1, n, N, 3): every module's outcome at reset and after each step."""
    keys = jax.random.split(jax.random.key(0), n)
    actions = jax.random.uniform(jax.random.key(1), (steps, n, 4), minval=-1, maxval=1)

    @jax.jit
    def run(keys, actions):
        first = jax.vmap(env.reset)(keys)
        step = lambda s, a: (lambda s: (s, s.info["outcomes"]))(jax.vmap(env.step)(s, a))  # noqa: E731
        return first.info["outcomes"], jax.lax.scan(step, first, actions)[1]

    first, rest = jax.device_get(run(keys, actions))
    return np.concatenate([first[None], rest])


def main(args: Args) -> dict:
    c, m = (outcomes(tasks.make(args.task, b), args.envs, args.steps) for b in ("c", "mjx"))
    diff = np.abs(c - m).max(axis=(2, 3))  # (steps + 1, envs)
    parted = diff > args.tol
    first = np.where(parted.any(0), parted.argmax(0), args.steps + 1)  # first step past tol
    record = {"command": f"python benchmarks/physics_agreement.py --out {args.out}",
              "date": datetime.date.today().isoformat(), "device": device_description(),
              "versions": library_versions(), "args": {k: str(v) for k, v in
                                                       dataclasses.asdict(args).items()},
              "max_diff_per_step": [float(x) for x in diff.max(1)],
              "share_within_tol_per_step": [float(x) for x in (~parted).mean(1)],
              "first_step_past_tol": {"min": int(first.min()), "median": float(np.median(first)),
                                      "never_within_run": int((first > args.steps).sum())}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record["first_step_past_tol"]), "share within tol at steps 1, 5, 10, 25, 50:",
          [round(record["share_within_tol_per_step"][t], 2) for t in (1, 5, 10, 25, 50)])
    return record


if __name__ == "__main__":
    main(tyro.cli(Args))
