"""Developmental order on one task (SPEC finding 1, the appendix's Fig. 2): one seed of one agent
under a protocol's budget, its per-module curves written after every chunk, resumable.

    python benchmarks/developmental.py --out leaderboard/benchmarks/developmental_4m_curious.json

Trains the `--protocol` cell (default `paper`: the original budget, batch 4 864) of `--agent` on
`--task` for `--seed`, one chunk of `--chunk-epochs` at a time, through the runner: the cell,
its id and its checkpoints under `--work-dir` are the ones `curious-bench run --protocol paper
--task ModularFetch-4M-v2 --agent curious --seeds 0` uses, so either command resumes the other's
run. After every chunk it rewrites the record (`--out`, JSON: per epoch and module the
evaluation success, competence, learning progress and selection probability, and the env steps
at which each module's success first reached 0.5 and 0.9) and the Fig. 2-style figure (`.png`
next to it). Stop it at any time (Ctrl-C, kill); the same command goes on from the last chunk.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys

import numpy as np

from curious_bench import cli, figures, protocol, provenance, runner, runtime, stats, tasks
from curious_bench.store import Trial

PER_MODULE = ("eval_success", "competence", "lp", "selector_probs")


@dataclasses.dataclass(frozen=True)
class Args:
    out: pathlib.Path
    """the JSON record (its figure: the same path with .png)"""
    protocol: str = "paper"
    """the protocol whose budget the cell runs"""
    task: str = "4M"
    """a fetch task code (4M) or a registered task id"""
    agent: str = "curious"
    """the agent, a registered name"""
    seed: int = 0
    """the seed"""
    chunk_epochs: int = 2
    """epochs per jitted call (a record and a checkpoint after each)"""
    work_dir: pathlib.Path = pathlib.Path("results")
    """checkpoints, under work_dir/checkpoints/<cell id>, as `curious-bench run` keeps them"""

    def check(self) -> None:
        cli.check_at_least(1, chunk_epochs=self.chunk_epochs)

    @property
    def task_id(self) -> str:
        return self.task if self.task in tasks.list_tasks() else tasks.fetch_id(self.task)


def crossings(success: np.ndarray, env_steps: np.ndarray) -> dict:
    """Per threshold, per module: env steps at which success first reached it, None if not
    yet (censored at the run's last epoch)."""
    out = {}
    for threshold in stats.COMPETENCE_THRESHOLDS:
        steps, censored = stats.time_to_competence(success, env_steps, threshold)
        out[str(threshold)] = [None if c or not np.isfinite(s) else int(s)
                               for s, c in zip(steps, censored)]
    return out


def record_of(cell, records: dict, wall: np.ndarray, names: list[str], achievable: list[bool],
              command: str) -> dict:
    """The JSON record of seed 0 of `records` (the runner's, leading axes seeds and epochs)."""
    per_epoch = {k: np.asarray(records[k][0]).tolist() for k in PER_MODULE if k in records}
    env_steps = np.asarray(records["env_steps"][0])
    return {"command": command, "cell_id": protocol.cell_id(cell), "task": cell.task_id,
            "agent": cell.agent_name, "seed": cell.seeds[0],
            "protocol": f"{cell.protocol} v{cell.protocol_version}", "train": repr(cell.train),
            "device": provenance.device_description(), "versions": provenance.library_versions(),
            "modules": names, "achievable": achievable,
            "epochs": np.asarray(records["epoch"][0]).tolist(), "env_steps": env_steps.tolist(),
            "wall_s": np.round(wall, 1).tolist(),
            "first_reached": crossings(np.asarray(records["eval_success"][0]), env_steps),
            **per_epoch}


def as_trial(record: dict, n_eval: int) -> Trial:
    """The record as a store Trial, so `figures.module_curves` draws it."""
    meta = {"module_names_json": json.dumps(record["modules"]),
            "achievable_json": json.dumps(record["achievable"]),
            "config_json": json.dumps({"train": {"n_eval": n_eval}})}
    epochs = {k: np.asarray(record[k], float) for k in PER_MODULE if k in record}
    epochs["epoch"] = np.asarray(record["epochs"])
    epochs["env_steps"] = np.asarray(record["env_steps"])
    return Trial(meta, epochs)


def run(args: Args) -> None:
    runtime.enable_compile_cache()
    cell, = protocol.get_protocol(args.protocol).cells((args.task_id,), (args.agent,),
                                                       (args.seed,))
    env = tasks.make(cell.task_id)
    names = [m.name for m in env.config.modules]
    achievable = [bool(a) for a in np.asarray(env.modules.achievable)]
    command = "python " + " ".join(["benchmarks/developmental.py", *sys.argv[1:]])
    figure = args.out.with_suffix(".png")

    def write(records, wall):
        record = record_of(cell, records, wall, names, achievable, command)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(record, indent=1) + "\n")
        tmp.replace(args.out)  # atomic: a kill leaves the old record or the new one
        steps = record["env_steps"][-1]
        figures.module_curves(as_trial(record, cell.train.n_eval),
                              f"{cell.agent_name} on {cell.task_id}, seed {args.seed}, "
                              f"{cell.protocol} budget: {steps:,} env steps", figure)
        last = np.round(np.asarray(record["eval_success"][-1]), 2)
        print(f"epoch {record['epochs'][-1]}: {steps} env steps, success {dict(zip(names, last))}"
              f", {record['wall_s'][-1]:.0f} s", flush=True)

    result = runner.run_cell(cell, str(args.work_dir), chunk_epochs=args.chunk_epochs,
                             on_chunk=write)
    if result.resumed_from_epoch == cell.train.n_epochs:  # finished before (e.g. by the CLI)
        write(result.records, result.epoch_wall)


def main(argv: list[str] | None = None) -> int:
    return cli.script_main(Args, run, argv, prog="benchmarks/developmental.py",
                           description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
