"""The runner's resume paths on the stand-in task (tiny budget): a crash between the records and
the checkpoint write, an unreadable newest checkpoint, a killed save's temporary directory; the
driver reruns only unfinished seeds, never overwrites a finished trial, prunes checkpoints."""

import dataclasses

import numpy as np
import pytest

from curious_bench import protocol as proto
from curious_bench import runner
from curious_bench.baselines import checkpoint
from curious_bench.store import Store

SMOKE = proto.get_protocol("smoke")
CELL = proto.CellSpec(proto.STANDIN_TASK, "muvfa-random", (0, 1),
                      dataclasses.replace(SMOKE.train, n_epochs=3), SMOKE.name, SMOKE.version)


def _directory(work):
    return work / "checkpoints" / proto.cell_id(CELL)


def _assert_same_records(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _crash_on_save(monkeypatch, at_call):
    """Make the `at_call`-th checkpoint save die: the records of that epoch are already out."""
    real, calls = checkpoint.save, []

    def save(*args, **kwargs):
        calls.append(1)
        if len(calls) == at_call:
            raise KeyboardInterrupt("killed between the records and the checkpoint")
        return real(*args, **kwargs)

    monkeypatch.setattr(checkpoint, "save", save)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    root = tmp_path_factory.mktemp("whole")
    with Store(root / "r.sqlite") as store:
        (result,) = runner.run_cells([CELL], store, root / "work")
    return result, root


def test_driver_prunes_to_the_final_checkpoint(uninterrupted):
    result, root = uninterrupted
    assert result.resumed_from_epoch == 0
    assert checkpoint.all_steps(_directory(root / "work")) == [CELL.train.n_epochs]
    assert (_directory(root / "work") / runner.HISTORY_FILE).exists()


def test_records_ahead_of_the_checkpoint_resume_exactly(uninterrupted, tmp_path, monkeypatch,
                                                        capsys):
    with monkeypatch.context() as m:
        _crash_on_save(m, at_call=2)
        with pytest.raises(KeyboardInterrupt):
            runner.run_cell(CELL, str(tmp_path), show_progress=False)
    directory = _directory(tmp_path)
    assert checkpoint.all_steps(directory) == [1]
    with np.load(directory / runner.HISTORY_FILE) as f:
        assert f["epoch"].shape[1] == 2  # the records got one epoch further than the checkpoint
    capsys.readouterr()
    resumed = runner.run_cell(CELL, str(tmp_path))
    assert resumed.resumed_from_epoch == 1
    # Not a terminal (captured), so one progress line per chunk, counted from the resume.
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ": epoch " in ln]
    assert [ln.split(": epoch ")[1].split()[0] for ln in lines] == ["2/3", "3/3"]
    assert all("elapsed, ETA" in ln for ln in lines)
    _assert_same_records(resumed.records, uninterrupted[0].records)


def _damage(directory, step):
    files = [p for p in (directory / str(step)).rglob("*") if p.is_file()]
    assert files
    for p in files:
        p.write_bytes(b"garbage")


def test_unreadable_newest_checkpoint_falls_back(uninterrupted, tmp_path, monkeypatch, capsys):
    with monkeypatch.context() as m:
        _crash_on_save(m, at_call=3)
        with pytest.raises(KeyboardInterrupt):
            runner.run_cell(CELL, str(tmp_path), show_progress=False)
    directory = _directory(tmp_path)
    assert checkpoint.all_steps(directory) == [1, 2]
    _damage(directory, 2)
    stale = directory / "3.orbax-checkpoint-tmp-1700000000000000"  # what a SIGKILLed save leaves
    stale.mkdir()
    (stale / "partial").write_bytes(b"x")
    resumed = runner.run_cell(CELL, str(tmp_path), show_progress=False)
    assert "step 2 is unreadable" in capsys.readouterr().err
    assert resumed.resumed_from_epoch == 1
    _assert_same_records(resumed.records, uninterrupted[0].records)
    assert not stale.exists()
    assert checkpoint.all_steps(directory) == [2, 3]


def test_driver_reruns_only_unfinished_seeds(uninterrupted, tmp_path):
    result, _ = uninterrupted
    with Store(tmp_path / "r.sqlite") as store:
        trials, epochs = runner.result_rows(result)
        seed0 = proto.trial_id(CELL, 0)
        store.write_results([t for t in trials if t["trial_id"] == seed0],
                             [e for e in epochs if e["trial_id"] == seed0])
        (todo,) = runner.pending([CELL], store)
        assert todo.seeds == (1,) and proto.trial_id(todo, 1) == proto.trial_id(CELL, 1)
        before = store.con.execute("SELECT * FROM epochs WHERE trial_id = ?", [seed0]).fetchall()
        (rerun,) = runner.run_cells([CELL], store, tmp_path / "work")
        assert rerun.cell.seeds == (1,)
        assert store.finished(result.trial_ids) == set(result.trial_ids)
        after = store.con.execute("SELECT * FROM epochs WHERE trial_id = ?", [seed0]).fetchall()
        assert [tuple(r) for r in after] == [tuple(r) for r in before]
        assert runner.pending([CELL], store) == []


class RecordingExecutor:
    """An executor that records the function it is given and runs nothing."""

    def map(self, fn, items):
        self.fn, self.items = fn, list(items)
        return iter(())


def test_cells_are_sent_with_an_absolute_work_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    executor = RecordingExecutor()
    with Store(tmp_path / "r.sqlite") as store:
        assert runner.run_cells([CELL], store, "relative/work", executor) == []
    assert executor.items == [CELL]
    assert executor.fn.keywords["work_dir"] == str(tmp_path / "relative" / "work")


def test_result_rows_refuse_ids_the_driver_does_not_recognise():
    """Trial and epoch rows both carry the driver's ids; a worker that resolved the cell to
    other ids (another registry) is refused instead of writing rows under two names."""
    import dataclasses

    import numpy as np

    from curious_bench import protocol as proto
    from curious_bench import runner

    cell = proto.get_protocol("smoke").cells()[0]
    n = len(cell.seeds)
    records = {"epoch": np.ones((n, 1)), "env_steps": np.full((n, 1), 8.0),
               "eval_success_mean": np.zeros((n, 1))}
    good = runner.CellResult(
        cell=cell, cell_id=proto.cell_id(cell),
        trial_ids=tuple(proto.trial_id(cell, s) for s in cell.seeds), records=records,
        epoch_wall=np.ones(1), wall_time=1.0, compile_time=0.5, env_steps=8, peak_memory=None,
        versions={}, device="cpu", module_names=("reach",), achievable=(True,),
        resumed_from_epoch=0)
    trials, epochs = runner.result_rows(good)
    assert [t["trial_id"] for t in trials] == [e["trial_id"] for e in epochs]
    stale = dataclasses.replace(good, trial_ids=("0" * 16,) * n)
    with pytest.raises(ValueError, match="the worker resolved the cell"):
        runner.result_rows(stale)
