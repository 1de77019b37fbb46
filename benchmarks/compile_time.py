"""Compile time of a protocol's cells, as the runner spends it, from a cold compile cache.

    python benchmarks/compile_time.py --protocol quick --label after \
        --out leaderboard/benchmarks/compile_time.json

Runs every cell of the protocol, in the protocol's order, for `--epochs` epochs (default 1: the
program that trains one epoch is the one every chunk of a real run calls, so a real run
compiles nothing more) through `runner.run_cell`, in one process with a fresh persistent
compile cache, as `curious-bench run` does on a fresh machine. Per cell it records the
runner's `compile_time` (what the results store keeps), the wall time, and JAX's own
monitoring totals: seconds tracing, lowering and in the XLA backend, and persistent-cache hits.

The record keeps one entry per `--label`, so the same command run with an older checkout of the
package (its own venv, this script's path) and with this one writes the before/after pair into
one file; `--records DIR` saves each cell's records too, for a bitwise comparison of the two.
So that an older checkout can run it, it uses none of this checkout's package API before the
run: its options are parsed by tyro directly (as the CLI's are), not through `curious_bench.cli`.
"""

from __future__ import annotations

import collections
import dataclasses
import datetime
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import tyro

EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace_s",
          "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
          "/jax/core/compile/backend_compile_duration": "backend_s"}


@dataclasses.dataclass(frozen=True)
class Args:
    label: str
    """names this run in the record, e.g. before"""
    protocol: str = "quick"
    """the protocol whose cells are compiled and run"""
    epochs: int = 1
    """epochs per cell"""
    seeds: int | None = None
    """seeds 0..n-1 (default: the protocol's; the seed count is part of the compiled program)"""
    out: pathlib.Path | None = None
    """the JSON record (one entry per label)"""
    records: pathlib.Path | None = None
    """save each cell's records as DIR/<task>_<agent>.npz"""


def parse_args(argv=None) -> Args:
    args = tyro.cli(Args, args=argv, prog="benchmarks/compile_time.py",
                    description=__doc__.split("\n\n")[0])
    if args.epochs < 1 or (args.seeds is not None and args.seeds < 1):
        sys.exit("benchmarks/compile_time.py: error: --epochs and --seeds must be >= 1")
    return args


def _commit(package_dir: pathlib.Path) -> str:
    """The measured code's git commit (`+dirty` with uncommitted changes), or `unknown`."""
    try:
        head = subprocess.run(["git", "-C", str(package_dir), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(package_dir), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def main(argv=None):
    args = parse_args(argv)
    cache_dir = tempfile.mkdtemp(prefix="compile_time_cache_")
    os.environ["CURIOUS_BENCH_JAX_CACHE"] = cache_dir  # cold: nothing compiled before
    from curious_bench import protocol, provenance, runner, runtime

    runtime.enable_compile_cache()
    import jax
    import numpy as np

    totals: collections.Counter = collections.Counter()
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, secs, **_: totals.update({EVENTS[event]: secs}) if event in EVENTS
        else None)
    jax.monitoring.register_event_listener(
        lambda event, **_: totals.update({"cache_hits": 1})
        if event == "/jax/compilation_cache/cache_hits" else None)

    proto = protocol.get_protocol(args.protocol)
    code_commit = _commit(pathlib.Path(protocol.__file__).parent)  # before the code can change
    seeds = None if args.seeds is None else tuple(range(args.seeds))
    cells = proto.cells(seeds=seeds)
    rows, work_dir = [], tempfile.mkdtemp(prefix="compile_time_work_")
    for i, cell in enumerate(cells):
        cell = dataclasses.replace(cell, train=dataclasses.replace(cell.train,
                                                                   n_epochs=args.epochs))
        before = dict(totals)
        start = time.perf_counter()
        result = runner.run_cell(cell, work_dir, show_progress=False)
        wall = time.perf_counter() - start
        row = dict(task=cell.task_id, agent=cell.agent_name, seeds=len(cell.seeds),
                   runner_compile_s=round(result.compile_time, 2), wall_s=round(wall, 2),
                   **{k: round(totals[k] - before.get(k, 0), 2) for k in
                      (*EVENTS.values(), "cache_hits")})
        rows.append(row)
        print(f"[{i + 1}/{len(cells)}] {row}", flush=True)
        if args.records is not None:
            args.records.mkdir(parents=True, exist_ok=True)
            # A protocol with seed groups has several cells per (task, agent): name the seeds.
            parts = sum((c.task_id, c.agent_name) == (cell.task_id, cell.agent_name)
                        for c in cells)
            seeds = "" if parts == 1 else "_seeds" + "-".join(map(str, cell.seeds))
            np.savez(args.records / f"{cell.task_id}_{cell.agent_name}{seeds}.npz",
                     **result.records)

    run = dict(label=args.label, code_commit=code_commit,
               protocol=args.protocol, protocol_version=proto.version, epochs=args.epochs,
               cells=rows,
               total_runner_compile_s=round(sum(r["runner_compile_s"] for r in rows), 1),
               total_backend_s=round(sum(r["backend_s"] for r in rows), 1),
               total_trace_s=round(sum(r["trace_s"] for r in rows), 1),
               date=datetime.date.today().isoformat(), device=provenance.device_description(),
               versions=provenance.library_versions())
    print(f"{args.label}: runner compile {run['total_runner_compile_s']} s over {len(rows)} "
          f"cells (backend {run['total_backend_s']} s, trace {run['total_trace_s']} s)")
    if args.out is not None:
        record = json.loads(args.out.read_text()) if args.out.exists() else {}
        record["command"] = ("python benchmarks/compile_time.py --protocol "
                             f"{args.protocol} --label LABEL --out {args.out}")
        record["runs"] = [r for r in record.get("runs", []) if r["label"] != args.label] + [run]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
