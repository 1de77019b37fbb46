"""A diverging trial is not a result: stored as failed at the epoch it diverged, shown as failed
on the leaderboard (never as 0 success), and not rerun; older stores upgrade without loss."""

import dataclasses
import sqlite3

import numpy as np
import pytest
from rich.console import Console

from curious_bench import leaderboard as lb
from curious_bench import protocol as proto
from curious_bench import results, runner
from curious_bench import store as st
from curious_bench.baselines import agents

SMOKE = proto.get_protocol("smoke")
BASE = agents.get("muvfa-random")
# Adam moves every weight by about the learning rate in its first step: at 1e30 the critic's
# outputs overflow float32 within the first epoch's updates.
DIVERGING = dataclasses.replace(BASE, name="diverging-test",
                                description="muvfa-random at a learning rate of 1e30",
                                actor_critic=dataclasses.replace(BASE.actor_critic, actor_lr=1e30,
                                                         critic_lr=1e30))


@pytest.fixture(scope="module")
def diverged(tmp_path_factory):
    agents.register(DIVERGING, overwrite=True)
    try:
        root = tmp_path_factory.mktemp("diverged")
        cell = proto.CellSpec(proto.STANDIN_TASK, DIVERGING.name, (0, 1),
                              dataclasses.replace(SMOKE.train, n_epochs=3), SMOKE.name,
                              SMOKE.version)
        with st.Store(root / "r.sqlite") as store:
            (result,) = runner.run_cells([cell], store, root / "work")
        yield cell, result, root
    finally:  # other tests count the registered agents
        agents._AGENTS._items.pop(DIVERGING.name, None)


def test_a_diverging_run_is_stored_as_failed_at_its_epoch(diverged):
    cell, result, root = diverged
    assert all(e is not None for e in result.failed_epoch)
    # every seed diverged, so the cell stopped there rather than training NaNs to the end
    assert result.records["epoch"].shape[1] == max(result.failed_epoch) < cell.train.n_epochs
    with st.Store(root / "r.sqlite", create=False) as store:
        assert store.trials() == []  # nothing finished
        failed = store.trials(status="failed")
        assert [t.meta["failed_epoch"] for t in failed] == list(result.failed_epoch)
        for t in failed:  # its records end at the epoch where it diverged
            assert t.epochs["epoch"].tolist() == list(range(1, t.meta["failed_epoch"] + 1))


def test_a_failed_trial_is_not_rerun(diverged):
    cell, _, root = diverged
    console = Console(record=True, width=200)
    with st.Store(root / "r.sqlite", create=False) as store:
        assert runner.pending([cell], store) == []
        assert runner.run_cells([cell], store, root / "work", console=console) == []
    assert "2 trials failed earlier (training diverged) and are not rerun" in console.export_text()


def test_the_leaderboard_shows_failed_trials_as_failed(diverged, tmp_path):
    _, result, root = diverged
    paths = lb.write(root / "r.sqlite", tmp_path, with_figures=False)
    text = paths["md"].read_text()
    epochs = ", ".join(map(str, sorted(result.failed_epoch)))
    assert f"0 + 2 failed (diverged at epochs {epochs})" in text
    assert "failed: every seed diverged" in text
    assert "0.000" not in text  # not shown as a zero success


def _result(failed_epoch, n_seeds=2, n_epochs=3):
    """A hand-made result of the stand-in's smoke cell (no training)."""
    cell = proto.CellSpec(proto.STANDIN_TASK, "muvfa-random", tuple(range(n_seeds)),
                          dataclasses.replace(SMOKE.train, n_epochs=n_epochs), SMOKE.name,
                          SMOKE.version)
    epochs = np.tile(np.arange(1, n_epochs + 1), (n_seeds, 1))
    finite = np.ones((n_seeds, n_epochs), bool)
    for seed, e in enumerate(failed_epoch):
        if e is not None:
            finite[seed, e - 1:] = False
    records = dict(epoch=epochs, env_steps=100 * epochs, episodes=epochs, finite=finite,
                   eval_success_mean=np.full((n_seeds, n_epochs), 0.5),
                   eval_success=np.tile([0.5, 0.5, np.nan], (n_seeds, n_epochs, 1)),
                   critic_loss=np.where(finite, 1.0, np.nan))
    return runner.CellResult(
        cell=cell, cell_id=proto.cell_id(cell), trial_ids=tuple(proto.trial_id(cell, s)
                                                                for s in cell.seeds),
        records=records, epoch_wall=np.arange(1.0, n_epochs + 1), wall_time=3.0,
        compile_time=1.0, env_steps=300, peak_memory=None, versions={}, device="cpu",
        module_names=("reach", "push0", "distract0"), achievable=(True, True, False),
        resumed_from_epoch=0, failed_epoch=runner.failed_epochs(records))


def test_failed_epochs_is_the_first_non_finite_epoch():
    assert _result((None, 2)).failed_epoch == (None, 2)
    assert _result((1, None)).failed_epoch == (1, None)


def test_one_diverged_seed_fails_alone(tmp_path):
    result = _result((None, 2))
    trials, epochs = runner.result_rows(result)
    assert [t.get("status", "finished") for t in trials] == ["finished", "failed"]
    assert [t.get("failed_epoch") for t in trials] == [None, 2]
    assert [sum(e["trial_id"] == t["trial_id"] for e in epochs) for t in trials] == [3, 2]
    assert all("critic_loss" in e["metrics_json"] and "finite" not in e["metrics_json"]
               for e in epochs)
    with st.Store(tmp_path / "r.sqlite") as store:
        store.write_results(trials, epochs)
        assert store.finished(result.trial_ids) == {result.trial_ids[0]}
        assert store.failed(result.trial_ids) == {result.trial_ids[1]}
        rows = results.build_rows(store.trials(), failed=store.trials(status="failed"))
    (row,) = rows
    assert row.seeds == 1 and row.failed_epochs == (2,)
    assert lb._seeds(row) == "1 + 1 failed (diverged at epoch 2)"
    assert "1 failed (diverged at epoch 2)" in lb.to_markdown(rows, lb.DEFAULT_BASELINE)


def test_a_failed_row_needs_its_epoch():
    trials, epochs = runner.result_rows(_result((None, 2)))
    trials[1]["failed_epoch"] = None
    with pytest.raises(ValueError, match="status 'failed' with failed_epoch None"):
        with st.Store(":memory:") as store:
            store.write_results(trials, epochs)


# The version-1 schema, as stores written before the failed status (and before three epochs
# columns took their records' names) have it.
V1_SCHEMA = """CREATE TABLE trials (
  trial_id TEXT PRIMARY KEY, cell_id TEXT NOT NULL, protocol TEXT NOT NULL,
  protocol_version INTEGER NOT NULL, task TEXT NOT NULL, agent TEXT NOT NULL,
  seed INTEGER NOT NULL, status TEXT NOT NULL CHECK (status IN ('running', 'finished')),
  config_json TEXT NOT NULL, versions_json TEXT, device TEXT, module_names_json TEXT,
  achievable_json TEXT, n_epochs INTEGER, wall_time REAL, compile_time REAL, env_steps INTEGER,
  peak_memory INTEGER, updated_at TEXT NOT NULL DEFAULT (datetime('now'))
);
CREATE TABLE epochs (
  trial_id TEXT NOT NULL REFERENCES trials(trial_id), epoch INTEGER NOT NULL,
  env_steps INTEGER, wall_time REAL, success_mean REAL, success_json TEXT,
  competence_json TEXT, lp_json TEXT, probs_json TEXT, metrics_json TEXT,
  PRIMARY KEY (trial_id, epoch)
);
CREATE INDEX trials_by_cell ON trials(protocol, task, agent);"""


def _v1_store(path, trials, epochs):
    con = sqlite3.connect(path)
    con.executescript(f"PRAGMA application_id = {st.APPLICATION_ID}; PRAGMA user_version = 1; "
                      f"{V1_SCHEMA}")
    fields = [f for f in st.TRIAL_FIELDS if f != "failed_epoch"]
    for row in trials:
        row = {**row, "status": "finished"}
        con.execute(f"INSERT INTO trials ({', '.join(fields)}) VALUES "
                    f"({', '.join('?' * len(fields))})", [row.get(k) for k in fields])
    columns = [st.OLD_COLUMNS.get(f, f) for f in st.EPOCH_FIELDS]
    con.executemany(f"INSERT INTO epochs ({', '.join(columns)}) VALUES "
                    f"({', '.join('?' * len(columns))})",
                    [[row.get(k) for k in st.EPOCH_FIELDS] for row in epochs])
    con.commit()
    con.close()


def test_a_version_1_store_is_read_as_is_and_upgraded_on_the_first_write(tmp_path):
    path = tmp_path / "v1.sqlite"
    trials, epochs = runner.result_rows(_result((None, None)))
    _v1_store(path, trials, epochs)
    before = path.read_bytes()
    with st.Store(path, create=False) as store:  # reading leaves the file as it was
        old = store.trials()
        assert len(old) == 2 and old[0].meta["failed_epoch"] is None
        np.testing.assert_array_equal(old[0].epochs["eval_success_mean"], [0.5] * 3)
        assert old[0].epochs["eval_success"].shape == (3, 3)
    assert path.read_bytes() == before
    failed_trials, failed_epochs = runner.result_rows(_result((None, None, 1), n_seeds=3))
    with st.Store(path) as store:
        kept = store.write_results(failed_trials, failed_epochs)
        assert kept == {t["trial_id"] for t in trials}  # the old rows are not overwritten
        assert store.con.execute("PRAGMA user_version").fetchone()[0] == st.SCHEMA_VERSION
        assert len(store.trials()) == 2 and len(store.trials(status="failed")) == 1
        assert [t.epochs["epoch"].tolist() for t in store.trials()] == [[1, 2, 3]] * 2
        assert [t.epochs["eval_success_mean"].tolist() for t in store.trials()] == [[0.5] * 3] * 2
        assert store.con.execute("PRAGMA foreign_key_check").fetchall() == []
        columns = {r[1] for r in store.con.execute("PRAGMA table_info(epochs)")}
        assert set(st.EPOCH_FIELDS) == columns
