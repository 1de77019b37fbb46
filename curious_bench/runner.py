"""The runner: cells (task x agent, seeds vmapped) -> per-epoch records -> the results store.

`run_cell(cell, work_dir)` trains one cell and never touches the store, so any executor can run
it anywhere: it builds the env and agent, compiles `vmap` over seeds once, runs the epochs in
chunks (one jitted call per chunk), and after every chunk writes the records so far and then an
orbax checkpoint under `work_dir/checkpoints/<cell_id>/`. Started again, it resumes from the
latest readable checkpoint that its records cover (an unreadable newest step is deleted, with a
warning, and an older kept step used). `run_cells(cells, store, work_dir, executor)` is the driver
and the store's one writer: it runs only the seeds not finished in the store, writes each result
in one transaction as it arrives, and then prunes the cell's checkpoints to the final one (which
`curious-bench render` reads).
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import os
import pathlib
import shutil
import sys
import time
import zipfile
from typing import Callable, Iterable

import jax
import jax.numpy as jnp
import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
)
from rich.text import Text

from curious_bench import interrupts, stats
from curious_bench.baselines import train
from curious_bench.core.errors import UserError
from curious_bench.executors import Executor, LocalExecutor
from curious_bench.protocol import (
    DEFAULT_CHUNK_EPOCHS,
    CellSpec,
    cell_id,
    resolved_config,
    trial_id,
)
from curious_bench.provenance import device_description, library_versions, peak_memory
from curious_bench.seed_sharding import SeedProgram
from curious_bench.store import MODULE_RECORDS, Store, scalars_json, to_json

KEEP_CHECKPOINTS = 2  # while training: the newest, and one to fall back on if it is unreadable
HISTORY_FILE = "records.npz"  # records of the epochs done so far, next to the checkpoints
# Records with a column or a status of their own, not copied into metrics_json.
OWN_FIELDS = ("epoch", "episodes", "env_steps", "eval_success_mean", "finite")


@dataclasses.dataclass
class CellResult:
    """What one cell produced (picklable: numpy and plain Python only)."""

    cell: CellSpec
    cell_id: str
    trial_ids: tuple[str, ...]
    records: dict[str, np.ndarray]  # each (n_seeds, n_epochs, ...)
    epoch_wall: np.ndarray  # (n_epochs,) seconds since the cell began (compile included)
    wall_time: float  # seconds, this call and any interrupted ones it resumed
    compile_time: float  # seconds spent compiling in this call
    env_steps: int  # training env steps per seed
    peak_memory: int | None  # bytes: the device's peak if it reports one, else the process RSS
    versions: dict[str, str]
    device: str
    module_names: tuple[str, ...]
    achievable: tuple[bool, ...]
    resumed_from_epoch: int
    # Per seed: the first epoch (1-based) whose parameters or losses were not finite, or None.
    failed_epoch: tuple[int | None, ...] = ()
    # Per seed: the epoch its trial ended at by the budget's `stop_at`, or None (all epochs).
    stopped_epoch: tuple[int | None, ...] = ()


def failed_epochs(records: dict[str, np.ndarray]) -> tuple[int | None, ...]:
    """Per seed, the first epoch (1-based, as stored) at which training diverged, or None."""
    finite = np.asarray(records["finite"], bool)  # (seeds, epochs)
    epochs = np.asarray(records["epoch"])
    return tuple(int(epochs[i, np.argmin(row)]) if not row.all() else None
                 for i, row in enumerate(finite))


def stopped_epochs(records: dict[str, np.ndarray],
                   stop_at: float | None) -> tuple[int | None, ...]:
    """Per seed, the epoch (as stored) at which its mean eval success had held `stop_at`
    (`stats.first_held`), where its trial ends; None if it has not (or there is no `stop_at`).
    Per seed, so that a trial's records never depend on the seeds it was vmapped with."""
    if not records:
        return ()
    epochs = np.asarray(records["epoch"])
    held = [stats.first_held(curve, stop_at) for curve in records["eval_success_mean"]]
    return tuple(None if i is None else int(epochs[seed, i]) for seed, i in enumerate(held))


def _all_ended(records: dict[str, np.ndarray], stop_at: float | None) -> bool:
    """Every seed has diverged or reached `stop_at`: what is left would train nothing stored."""
    return bool(records) and all(f is not None or s is not None for f, s in
                                 zip(failed_epochs(records), stopped_epochs(records, stop_at)))


def seed_keys(seeds: tuple[int, ...]) -> jax.Array:
    return jnp.stack([jax.random.PRNGKey(s) for s in seeds])


# -- the history of records, saved atomically next to the checkpoints --------------------------
def _save_history(directory: pathlib.Path, records: dict[str, np.ndarray], wall: np.ndarray):
    directory.mkdir(parents=True, exist_ok=True)
    tmp = directory / (HISTORY_FILE + ".tmp.npz")
    with open(tmp, "wb") as f:
        np.savez(f, _epoch_wall=wall, **records)
        f.flush()
        os.fsync(f.fileno())  # on disk before the rename, or a power cut can leave it empty
    os.replace(tmp, directory / HISTORY_FILE)  # atomic: a crash leaves the old file or the new
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)  # the rename itself
    finally:
        os.close(fd)


def _load_history(directory: pathlib.Path, n_epochs: int):
    """Records of the first `n_epochs` epochs, or None when the file holds fewer."""
    path = directory / HISTORY_FILE
    if not path.exists():
        return None
    try:
        with np.load(path) as f:
            wall = f["_epoch_wall"]
            if wall.shape[0] < n_epochs:
                return None
            records = {k: f[k][:, :n_epochs] for k in f.files if k != "_epoch_wall"}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):  # damaged: as if missing
        return None
    return records, wall[:n_epochs]


def _warn(message: str) -> None:
    print(message, file=sys.stderr)


def _resume(directory: pathlib.Path, fresh_state, warn=_warn):
    """(state, records, epoch_wall, epochs done) from the newest readable checkpoint that the
    saved records cover, or a fresh start. The records may hold more epochs than the checkpoint
    (a crash between the two writes): they are cut to the checkpoint's epoch. Unreadable steps
    are deleted (the run saves those steps again)."""
    from curious_bench.baselines import checkpoint

    for step in reversed(checkpoint.all_steps(directory)):
        try:
            state, _ = checkpoint.restore(directory, fresh_state, step)
        except checkpoint.CheckpointUnreadable as e:
            warn(f"warning: {str(e).splitlines()[0]}; deleting it and trying an older step")
            checkpoint.delete(directory, step)
            continue
        done = int(np.asarray(state.epoch).reshape(-1)[0])
        history = _load_history(directory, done)
        if history is not None:
            records = history[0]
            if records and "finite" not in records:  # saved before divergence was recorded
                records["finite"] = np.ones(records["epoch"].shape, bool)
            return state, records, history[1], done
        break
    if directory.exists():  # no usable checkpoint with its records: start this cell afresh
        if checkpoint.all_steps(directory):
            warn(f"warning: no checkpoint in {directory} has its records; starting afresh")
        shutil.rmtree(directory)
    return fresh_state, {}, np.zeros((0,)), 0


def finalize_checkpoints(directory: pathlib.Path) -> None:
    """After a cell's results are in the store: keep only its final checkpoint (for `render`)
    and its records (small; a rerun into another store then needs no training)."""
    from curious_bench.baselines import checkpoint

    if checkpoint.all_steps(directory):
        checkpoint.prune(directory, keep=1)


def _append(records: dict, new: dict) -> dict:
    new = {k: np.asarray(v) for k, v in jax.device_get(new).items()}
    if not records:
        return new
    return {k: np.concatenate([records[k], new[k]], axis=1) for k in new}


SHARED_PROGRAMS = 8  # compiled programs (inits and training) a process keeps for later cells
_shared: collections.OrderedDict = collections.OrderedDict()


def _abstract(tree) -> tuple:
    return jax.tree.structure(tree), tuple((x.shape, x.dtype) for x in jax.tree.leaves(tree))


class _Programs:
    """One compiled `vmap(trainer.run(., n))` per chunk length n, its seeds spread over up to
    `max_devices` devices (`seed_sharding`), compile time accounted. Compiled programs are
    shared between the cells of a process: a cell whose task config (its backend included),
    trainer identity
    (`Trainer.program_identity`), state shapes, seed count and devices equal an earlier cell's
    runs that cell's program without compiling (curious, muvfa-random and inverse-competence
    on one task are one program)."""

    def __init__(self, task, trainer: train.Trainer, n_seeds: int, max_devices: int | None):
        self.trainer, self.compile_time = trainer, 0.0
        self.key = (task, trainer.program_identity(), n_seeds, max_devices)
        self.n_seeds, self.max_devices = n_seeds, max_devices

    def _get(self, key, compile_program: Callable):
        if key not in _shared:
            start = time.perf_counter()
            _shared[key] = compile_program()
            self.compile_time += time.perf_counter() - start
            while len(_shared) > SHARED_PROGRAMS:
                _shared.popitem(last=False)
        _shared.move_to_end(key)
        return _shared[key]

    def init(self, keys: jax.Array):
        """The seeds' fresh states; the selector's initial state enters as data."""
        selector_state = self.trainer.selector.init(self.trainer.env.num_modules)
        program = self._get(
            (self.key, "init", _abstract(selector_state)),
            lambda: jax.jit(jax.vmap(self.trainer.init_with, in_axes=(0, None))).lower(
                keys, selector_state).compile())
        return program(keys, selector_state)

    def __call__(self, state, n: int):
        program = self._get((self.key, _abstract(state), n), lambda: SeedProgram(
            lambda s: self.trainer.run(s, n), self.n_seeds, self.max_devices).compile(state))
        return program(state)


def _progress(console: Console):
    """A live bar on a terminal; elsewhere (a log file, CI, nohup) one line per chunk, since a
    live bar is drawn there only once, at the end."""
    if not console.is_terminal:
        return _LineProgress(console)
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("epochs  success {task.fields[success]}"), TimeElapsedColumn(),
                    TextColumn("ETA"), _PaceRemaining(), console=console)


def _clock(seconds: float) -> str:
    minutes, s = divmod(int(round(seconds)), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{s:02d}"


def pace_remaining(elapsed: float, done: int, total: int) -> float | None:
    """Seconds left at this pace, `done` of `total` epochs run in `elapsed` seconds (compile
    included); None before the first epoch."""
    return None if done <= 0 else elapsed / done * max(total - done, 0)


class _PaceRemaining(ProgressColumn):
    """Time left from the epochs run so far: rich's own column averages the last 30 s only, so
    with epochs of minutes it never has two samples and shows no estimate."""

    def render(self, task) -> Text:
        eta = pace_remaining(task.elapsed or 0.0, int(task.completed) - task.fields["first_epoch"],
                             int(task.total or 0) - task.fields["first_epoch"])
        return Text("-:--:--" if eta is None else _clock(eta), style="progress.remaining")


class _LineProgress:
    """The bar's fields as plain lines: `task: epoch 3/20  success 0.41  0:05:12 elapsed, ETA
    0:29:30`. The ETA is this process's pace (compile included) over the epochs left."""

    def __init__(self, console: Console):
        self.console, self.tasks = console, {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def add_task(self, description: str, *, total: int, completed: int = 0, **fields) -> int:
        self.tasks[len(self.tasks)] = dict(description=description, total=total,
                                           start_epoch=completed, start=time.perf_counter())
        return len(self.tasks) - 1

    def update(self, task: int, *, completed: int, success: str = "-") -> None:
        t = self.tasks[task]
        elapsed = time.perf_counter() - t["start"]
        eta = pace_remaining(elapsed, completed - t["start_epoch"], t["total"] - t["start_epoch"])
        self.console.print(f"{t['description']}: epoch {completed}/{t['total']}  success "
                           f"{success}  {_clock(elapsed)} elapsed, ETA "
                           f"{'-:--:--' if eta is None else _clock(eta)}",
                           highlight=False, markup=False, soft_wrap=True)


def check_chunk_epochs(chunk_epochs: int) -> None:
    """The one check of a chunk size, wherever it enters (the CLI, `run_cells`, `run_cell`)."""
    if chunk_epochs < 1:
        raise UserError(f"chunk_epochs (--chunk-epochs) must be >= 1, got {chunk_epochs}")


def run_cell(cell: CellSpec, work_dir: str, *, chunk_epochs: int = DEFAULT_CHUNK_EPOCHS,
             show_progress: bool = True, max_devices: int | None = None,
             on_chunk: Callable[[dict, np.ndarray], None] | None = None) -> CellResult:
    """Train one cell (all its seeds in one vmapped program, spread over up to `max_devices`
    devices, all by default), resuming from its checkpoint. `on_chunk(records, epoch_wall)`
    is called after every chunk is saved (records so far, leading axes seeds and epochs)."""
    from curious_bench.baselines import checkpoint

    check_chunk_epochs(chunk_epochs)
    env = cell.make_env()
    trainer = train.make_train(env, cell.train, cell.agent, cell.perturbation)
    cid, directory = cell_id(cell), pathlib.Path(work_dir) / "checkpoints" / cell_id(cell)
    start = time.perf_counter()
    programs = _Programs(cell.task_config, trainer, len(cell.seeds), max_devices)
    state, records, wall, done = _resume(directory, programs.init(seed_keys(cell.seeds)))
    resumed_from, prior_wall = done, float(wall[-1]) if wall.size else 0.0
    total = cell.train.n_epochs
    with _progress(Console(stderr=True)) if show_progress else _NoProgress() as bar:
        task = bar.add_task(f"{cell.task_id} {cell.agent_name} x{len(cell.seeds)}", total=total,
                            completed=done, success="-", first_epoch=done)
        stop_at = cell.train.stop_at
        while done < total and not _all_ended(records, stop_at):
            n = min(chunk_epochs, total - done)
            state, new = interrupts.wait(programs(state, n))  # a signal stops the wait at once
            with interrupts.deferred():  # a signal from here on stops after the checkpoint
                records = _append(records, new)
                elapsed = prior_wall + time.perf_counter() - start
                wall = np.concatenate([wall, np.full((n,), elapsed)])
                done += n
                _save_history(directory, records, wall)  # records first: a checkpoint implies them
                checkpoint.save(directory, state, {"cell_id": cid, "epoch": done,
                                                   "wall": elapsed}, keep=KEEP_CHECKPOINTS)
                if on_chunk is not None:
                    on_chunk(records, wall)
            success = float(np.nanmean(records["eval_success_mean"][:, -1]))
            bar.update(task, completed=done, success=f"{success:.2f}")
    return CellResult(
        cell=cell, cell_id=cid, trial_ids=tuple(trial_id(cell, s) for s in cell.seeds),
        records=records, epoch_wall=wall, wall_time=prior_wall + time.perf_counter() - start,
        compile_time=programs.compile_time, env_steps=int(records["env_steps"][0, -1]),
        peak_memory=peak_memory(), versions=library_versions(), device=device_description(),
        module_names=tuple(m.name for m in env.config.modules),
        achievable=tuple(bool(a) for a in np.asarray(env.modules.achievable)),
        resumed_from_epoch=resumed_from, failed_epoch=failed_epochs(records),
        stopped_epoch=stopped_epochs(records, cell.train.stop_at))


class _NoProgress:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def add_task(self, *args, **kwargs):
        return 0

    def update(self, *args, **kwargs):
        pass


# -- the driver ---------------------------------------------------------------------------------
def trial_rows(cell: CellSpec) -> list[dict]:
    """Store rows with a cell's trial metadata (status is set by the store)."""
    import json

    return [dict(trial_id=trial_id(cell, s), cell_id=cell_id(cell), protocol=cell.protocol,
                 protocol_version=cell.protocol_version, task=cell.task_id,
                 agent=cell.agent_name, seed=s, n_epochs=cell.train.n_epochs,
                 config_json=json.dumps(resolved_config(cell, s), sort_keys=True))
            for s in cell.seeds]


def result_rows(result: CellResult) -> tuple[list[dict], list[dict]]:
    """(trial rows, epoch rows) for the store from one cell's result."""
    import json

    shared = dict(versions_json=json.dumps(result.versions), device=result.device,
                  module_names_json=json.dumps(list(result.module_names)),
                  achievable_json=json.dumps(list(result.achievable)),
                  wall_time=result.wall_time, compile_time=result.compile_time,
                  env_steps=result.env_steps, peak_memory=result.peak_memory)
    trials = [{**row, **shared} for row in trial_rows(result.cell)]
    failed = result.failed_epoch or (None,) * len(trials)
    stopped = result.stopped_epoch or (None,) * len(trials)
    for row, epoch in zip(trials, failed):
        if epoch is not None:  # stored as failed, with its records up to that epoch
            row.update(status="failed", failed_epoch=epoch)
    # A trial's records end where it failed or stopped, whichever came first.
    last = [min((e for e in pair if e is not None), default=None)
            for pair in zip(failed, stopped)]
    # The driver's ids name both tables; a worker that resolved the cell to other ids (another
    # agent registry or package version) is refused rather than stored under two names.
    ids = tuple(row["trial_id"] for row in trials)
    if result.trial_ids != ids or result.cell_id != trials[0]["cell_id"]:
        raise UserError(f"{result.cell.task_id} {result.cell.agent_name}: the worker resolved "
                        f"the cell to trial ids {list(result.trial_ids)}, this driver to "
                        f"{list(ids)}; driver and workers must run the same package versions "
                        "and agent plug-ins")
    rec = result.records
    scalars = [k for k, v in rec.items() if v.ndim == 2 and k not in OWN_FIELDS]
    epochs = []
    for i, tid in enumerate(ids):
        for e in range(rec["epoch"].shape[1]):
            if last[i] is not None and rec["epoch"][i, e] > last[i]:
                break
            if stopped[i] is not None:  # its env steps: where it stopped
                trials[i]["env_steps"] = int(rec["env_steps"][i, e])
            row = dict(trial_id=tid, epoch=int(rec["epoch"][i, e]),
                       env_steps=int(rec["env_steps"][i, e]),
                       wall_time=float(result.epoch_wall[e]),
                       eval_success_mean=float(rec["eval_success_mean"][i, e]),
                       metrics_json=scalars_json({k: rec[k][i, e] for k in scalars}))
            for key in MODULE_RECORDS:  # per-module (N,) records: column `<name>_json`
                row[f"{key}_json"] = to_json(rec[key][i, e]) if key in rec else None
            epochs.append(row)
    return trials, epochs


def pending(cells: Iterable[CellSpec], store: Store) -> list[CellSpec]:
    """The part of each cell still to run: the whole cell when none of its seeds has ended
    (finished or failed) in the store, a cell of just those seeds when some have (a trial's id
    depends on its own seed only, so theirs match), nothing when all have. A failed trial is
    not rerun: the same config diverges the same way (it is deterministic)."""
    out = []
    for cell in cells:
        ids = {s: trial_id(cell, s) for s in cell.seeds}
        done = store.ended(ids.values())
        todo = tuple(s for s in cell.seeds if ids[s] not in done)
        if todo:
            out.append(cell if len(todo) == len(cell.seeds)
                       else dataclasses.replace(cell, seeds=todo))
    return out


def run_cells(cells: Iterable[CellSpec], store: Store, work_dir: str | os.PathLike,
              executor: Executor | None = None, *, chunk_epochs: int = DEFAULT_CHUNK_EPOCHS,
              console: Console | None = None) -> list[CellResult]:
    """Run the cells not yet finished in `store` and write each result as it arrives."""
    check_chunk_epochs(chunk_epochs)
    console = console or Console(stderr=True)
    cells = list(cells)
    todo = pending(cells, store)
    console.print(f"{len(cells) - len(todo)} of {len(cells)} cells already finished; "
                  f"running {len(todo)} ({sum(len(c.seeds) for c in todo)} unfinished trials)")
    failed = store.failed(trial_id(c, s) for c in cells for s in c.seeds)
    if failed:
        console.print(f"{len(failed)} trials failed earlier (training diverged) and are not "
                      "rerun: the same config diverges the same way; see the leaderboard")
    store.mark_running(row for cell in todo for row in trial_rows(cell))
    # Absolute, so that workers started elsewhere (Ray) and this driver name the same directory
    work_dir = os.path.abspath(work_dir)
    fn = functools.partial(run_cell, work_dir=work_dir, chunk_epochs=chunk_epochs)
    results = []
    arriving = (executor or LocalExecutor()).map(fn, todo)
    try:
        for result in arriving:
            results.append(_store_result(result, store, work_dir, console))
            if len(results) < len(todo):
                console.print(run_progress(results, todo))
    finally:  # on the way out too (an interrupt, an error): a Ray map cancels what still runs
        getattr(arriving, "close", lambda: None)()  # a generator has close(); any iterator will do
    return results


def run_progress(finished: list[CellResult], todo: list[CellSpec]) -> str:
    """'cells 2 of 6 done, about 1:20:00 left at the pace so far': the finished cells' seconds
    per epoch (compile included) over the epochs the other cells have left (a resumed cell's
    done epochs are not known here: counted as left, so the estimate errs long)."""
    epochs = sum(r.cell.train.n_epochs for r in finished)
    pace = sum(r.wall_time for r in finished) / max(epochs, 1)
    ids = {r.cell_id for r in finished}
    left = sum(c.train.n_epochs for c in todo if cell_id(c) not in ids)
    return (f"cells {len(finished)} of {len(todo)} done, about {_clock(pace * left)} left at "
            f"the pace so far")


def _store_result(result: CellResult, store: Store, work_dir: str,
                  console: Console) -> CellResult:
    """Write one arrived cell to the store, tidy its checkpoints, say what it was."""
    kept = store.write_results(*result_rows(result))
    if kept:  # e.g. another driver finished them meanwhile: theirs stay
        console.print(f"{len(kept)} trials were already finished in the store; kept those")
    finalize_checkpoints(pathlib.Path(work_dir) / "checkpoints" / result.cell_id)
    diverged = [f"seed {s} at epoch {e}" for s, e in
                zip(result.cell.seeds, result.failed_epoch) if e is not None]
    console.print(f"finished {result.cell.task_id} {result.cell.agent_name} "
                  f"({len(result.trial_ids)} seeds, {result.wall_time:.1f} s, "
                  f"compile {result.compile_time:.1f} s)"
                  + (f"; diverged (stored as failed): {', '.join(diverged)}"
                     if diverged else ""))
    return result
