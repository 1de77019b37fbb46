"""Scripted-controller success per module at given physics settings (the table in docs/tasks.md).

    python benchmarks/scripted_settings.py --timestep 0.01 --substeps 4 --iterations 4 \
        --ls-iterations 2 --impratio 0.5 --episodes 128 --seed 7

Also counts, for Push and Pick&Place, the episodes in which a lifted cube left the grasp (the
check of tests/test_scripted.py, counted instead of asserted).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pathlib
import sys
from typing import Literal

import jax
import numpy as np

from curious_bench import cli, provenance, tasks
from curious_bench.core.errors import UserError
from curious_bench.tasks import scene, scripted
from curious_bench.tasks.config import ORIGINAL_SETTINGS

OriginalOption = Literal[tuple(sorted(ORIGINAL_SETTINGS))]  # a task option the original sets
_PHYSICS = scene.PhysicsSettings()


def success_per_module(config: tasks.TaskConfig, episodes: int, seed: int) -> dict:
    env = tasks.make(config)
    run = jax.jit(jax.vmap(lambda rng, m: scripted.scripted_episode(env, rng, m),
                           in_axes=(0, None)))
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    success, dropped = {}, {}
    for m, module in enumerate(config.modules):
        if not module.achievable:
            continue
        name = config.module_names[m]
        final, (cube, grip, fingers) = jax.device_get(run(keys, m))
        success[name] = float(final.mean())
        if name.startswith(("push", "pickplace")):
            left = np.asarray(scripted.left_the_grasp(env, m, cube, grip, fingers))
            dropped[name] = int(left.any(axis=1).sum())
    return {"success": success, "episodes_where_a_lifted_cube_left_the_grasp": dropped}


def markdown_table(path: pathlib.Path) -> str:
    """The table in docs/tasks.md: one row per recorded run of this script."""
    rows = ["| physics | timestep x substeps | solver / line-search iterations | impratio | "
            "task options | starts (seed) | reach | push | pick&place | stack | lifted cube left "
            "the grasp (push, pick&place) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for line in path.read_text().splitlines():
        r = json.loads(line)
        ph, ok = r["physics"], r["success"]
        dropped = r["episodes_where_a_lifted_cube_left_the_grasp"]
        rows.append(
            f"| {r.get('backend', 'mjx')} | {ph['timestep']} x {ph['n_substeps']} | "
            f"{ph['solver_iterations']} / "
            f"{ph['ls_iterations']} | {ph['impratio']} | "
            f"{', '.join(f'{k} {v}' for k, v in r.get('task_options', {}).items()) or 'ours'} | "
            f"{r['episodes']} ({r['seed']}) | "
            + " | ".join(f"{ok[m]:.2f}" for m in ("reach", "push0", "pickplace0", "stack0on1"))
            + f" | {dropped['push0']}, {dropped['pickplace0']} |")
    return "\n".join(rows)


@dataclasses.dataclass(frozen=True)
class Args:
    timestep: float = _PHYSICS.timestep
    """physics timestep, seconds"""
    substeps: int = _PHYSICS.n_substeps
    """physics substeps per control step"""
    iterations: int = _PHYSICS.solver_iterations
    """solver iterations"""
    ls_iterations: int = _PHYSICS.ls_iterations
    """line-search iterations"""
    impratio: float = _PHYSICS.impratio
    """frictional-to-normal impedance ratio"""
    original: tuple[OriginalOption, ...] = ()
    """task options set to the original code's value (TaskConfig)"""
    backend: Literal["mjx", "c"] = "mjx"
    """the physics backend (tasks/physics.py)"""
    episodes: int = 32
    """scripted episodes (starts) per module"""
    seed: int = 0
    """the starts' seed"""
    out: pathlib.Path | None = None
    """append the record as one JSON line to this file"""
    table: pathlib.Path | None = None
    """print the markdown table of the records in this file and exit"""

    def physics(self) -> scene.PhysicsSettings:
        try:
            return scene.PhysicsSettings(self.timestep, self.substeps, self.iterations,
                                         self.ls_iterations, self.impratio)
        except ValueError as e:
            raise UserError(str(e)) from None

    def check(self) -> None:
        self.physics()
        cli.check_at_least(1, episodes=self.episodes)


def run(args: Args) -> None:
    if args.table is not None:
        print(markdown_table(args.table))
        return
    physics = args.physics()
    options = {name: ORIGINAL_SETTINGS[name] for name in args.original}
    config = dataclasses.replace(tasks.paper_task(0), physics=physics, backend=args.backend,
                                 **options)
    result = success_per_module(config, args.episodes, args.seed)
    record = {"physics": dataclasses.asdict(physics), **({"task_options": options} if options
                                                         else {}),
              **({"backend": args.backend} if args.backend != "mjx" else {}),
              "episodes": args.episodes,
              "seed": args.seed, **result, "device": provenance.device_description(),
              "versions": provenance.library_versions(), "date": datetime.date.today().isoformat()}
    print(json.dumps(record))
    if args.out is not None:
        with args.out.open("a") as f:
            f.write(json.dumps(record) + "\n")


def main(argv: list[str] | None = None) -> int:
    return cli.script_main(Args, run, argv, prog="benchmarks/scripted_settings.py",
                           description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
