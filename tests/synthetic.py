"""Stores the tests make themselves: a cell's records written as the runner writes them
(`runner.result_rows`), from success curves a test chooses, without training. A test of what
the code does with records reads these; only tests whose subject is a committed record read
`leaderboard/`."""

import numpy as np

from curious_bench import protocol as proto
from curious_bench import runner, tasks
from curious_bench.store import Store

DEVICE = "1 x cpu:synthetic"


def cell_result(cell: proto.CellSpec, success: np.ndarray, *, modules: np.ndarray | None = None,
                env_steps_per_epoch: int | None = None) -> runner.CellResult:
    """A `CellResult` for `cell` whose seed i has mean eval success `success[i, e]` at epoch e;
    `modules`: optional (seeds, epochs, N) per-module eval success (default: the mean in every
    achievable module). A seed reaching the budget's `stop_at` stops as the runner stops it."""
    success = np.asarray(success, np.float64)
    seeds, epochs = success.shape
    assert seeds == len(cell.seeds)
    config = tasks.task_config(cell.task_id)
    achievable = np.array([m.achievable for m in config.modules])
    if env_steps_per_epoch is None:
        train = cell.train
        env_steps_per_epoch = train.n_envs * train.cycles_per_epoch * config.episode_length
    if modules is None:
        modules = np.where(achievable, success[..., None], np.nan)
    epoch = np.broadcast_to(np.arange(1, epochs + 1), (seeds, epochs))
    records = {"epoch": epoch, "env_steps": epoch * env_steps_per_epoch,
               "eval_success_mean": success, "finite": np.ones((seeds, epochs), bool),
               "eval_success": np.asarray(modules, np.float64)}
    return runner.CellResult(
        cell=cell, cell_id=proto.cell_id(cell),
        trial_ids=tuple(proto.trial_id(cell, s) for s in cell.seeds), records=records,
        epoch_wall=np.arange(1, epochs + 1) * 10.0, wall_time=10.0 * epochs, compile_time=1.0,
        env_steps=int(epochs * env_steps_per_epoch), peak_memory=None, versions={},
        device=DEVICE, module_names=tuple(m.name for m in config.modules),
        achievable=tuple(bool(a) for a in achievable), resumed_from_epoch=0,
        failed_epoch=runner.failed_epochs(records),
        stopped_epoch=runner.stopped_epochs(records, cell.train.stop_at))


def write(store: Store, result: runner.CellResult) -> None:
    store.write_results(*runner.result_rows(result))
