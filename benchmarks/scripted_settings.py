"""Scripted-controller success per module at given physics settings (the README's table).

    python benchmarks/scripted_settings.py --timestep 0.01 --substeps 4 --iterations 4
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import jax

from curious_bench import tasks
from curious_bench.tasks import scene, scripted


def success_per_module(config: tasks.TaskConfig, episodes: int, seed: int) -> dict[str, float]:
    env = tasks.make(config)

    def episode(rng, module):
        state = env.reset(rng, module)
        step = lambda s, _: (env.step(s, scripted.scripted_action(env, s)), None)
        return jax.lax.scan(step, state, None, length=config.episode_length)[0].metrics["success"]

    run = jax.jit(jax.vmap(episode, in_axes=(0, None)))
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    achievable = [i for i, m in enumerate(config.modules) if m.achievable]
    return {config.module_names[m]: float(run(keys, m).mean()) for m in achievable}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timestep", type=float, default=scene.PhysicsSettings.timestep)
    p.add_argument("--substeps", type=int, default=scene.PhysicsSettings.n_substeps)
    p.add_argument("--iterations", type=int, default=scene.PhysicsSettings.solver_iterations)
    p.add_argument("--ls-iterations", type=int, default=scene.PhysicsSettings.ls_iterations)
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    physics = scene.PhysicsSettings(args.timestep, args.substeps, args.iterations,
                                    args.ls_iterations)
    config = dataclasses.replace(tasks.paper_task(0), physics=physics)
    result = success_per_module(config, args.episodes, args.seed)
    print(json.dumps({"physics": dataclasses.asdict(physics), "success": result}))


if __name__ == "__main__":
    main()
