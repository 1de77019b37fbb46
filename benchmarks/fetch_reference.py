"""Reference throughput: Gymnasium-Robotics FetchPickAndPlace-v4 stepped with random actions.

Runs in its own venv (Fetch needs mujoco < 3.4; curious_bench pins mujoco 4.x):

    python3.11 -m venv .venv-fetchref
    .venv-fetchref/bin/pip install -r benchmarks/requirements-fetch-reference.txt
    .venv-fetchref/bin/python benchmarks/fetch_reference.py --steps 5000

One env, one process, the C engine underneath: the usual way Fetch is used. Resets at the end of
each episode (truncation at 50 steps) are part of the timed loop, as in any training loop. The last
line of stdout is a JSON object {steps_per_s, ...}; env_throughput.py reads it. The one script
whose options argparse parses: its venv holds Gymnasium-Robotics and not this project (nor
tyro), so it may use the standard library only.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import io
import json
import platform
import statistics
import sys
import time


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env-id", default="FetchPickAndPlace-v4")
    p.add_argument("--steps", type=int, default=5000, help="timed env steps per repeat")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup", type=int, default=200, help="untimed env steps first")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    import gymnasium as gym
    with contextlib.redirect_stdout(io.StringIO()):  # gymnasium_robotics prints a notice
        import gymnasium_robotics
    gym.register_envs(gymnasium_robotics)

    env = gym.make(args.env_id)
    env.action_space.seed(args.seed)
    env.reset(seed=args.seed)
    inner = env.unwrapped
    resets = 0

    def run(n: int) -> None:
        nonlocal resets
        for _ in range(n):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
                resets += 1

    run(args.warmup)
    rates = []
    for r in range(args.repeats):
        resets = 0
        t0 = time.perf_counter()
        run(args.steps)
        dt = time.perf_counter() - t0
        rates.append(args.steps / dt)
        print(f"[fetch] repeat {r + 1}/{args.repeats}: {rates[-1]:,.0f} env steps/s "
              f"({args.steps} steps, {resets} resets, {dt:.2f} s)", file=sys.stderr, flush=True)
    env.close()

    timestep = float(inner.model.opt.timestep)
    n_substeps = int(getattr(inner, "n_substeps", 0)) or None
    print(json.dumps({
        "env_id": args.env_id,
        "steps_per_s": statistics.median(rates),
        "steps_per_s_repeats": rates,
        "steps_per_repeat": args.steps,
        "max_episode_steps": env.spec.max_episode_steps if env.spec else None,
        "physics_timestep_s": timestep,
        "n_substeps": n_substeps,
        "control_dt_s": timestep * n_substeps if n_substeps else None,
        "resets_timed": "included (reset at truncation)",
        "python": platform.python_version(),
        "versions": {k: _version(k) for k in
                     ("gymnasium-robotics", "gymnasium", "mujoco", "numpy")},
    }))


if __name__ == "__main__":
    main()
