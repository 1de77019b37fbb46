"""The results store: our marks, refusing foreign files untouched, atomic idempotent writes."""

import hashlib
import json
import sqlite3

import numpy as np
import pytest

from curious_bench import store as st


def _rows(trial="t1", epochs=3, status_seed=0):
    trial_row = dict(trial_id=trial, cell_id="c1", protocol="smoke", protocol_version=1,
                     task="PointPush-Standin-v1", agent="muvfa-random", seed=status_seed,
                     config_json=json.dumps({"seed": status_seed}), n_epochs=epochs,
                     module_names_json='["reach", "push0", "distract0"]',
                     achievable_json="[true, true, false]", env_steps=100 * epochs)
    epoch_rows = [dict(trial_id=trial, epoch=e + 1, env_steps=100 * (e + 1), wall_time=e + 0.5,
                       eval_success_mean=0.1 * e,
                       eval_success_json=st.to_json([0.1 * e, 0.2, np.nan]),
                       selector_probs_json=st.to_json([1 / 3] * 3), metrics_json="{}")
                  for e in range(epochs)]
    return trial_row, epoch_rows


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_new_store_is_marked_and_round_trips(tmp_path):
    path = tmp_path / "results.sqlite"
    trial, epochs = _rows()
    with st.Store(path) as s:
        s.mark_running([trial])
        assert s.finished(["t1"]) == set()
        s.write_results([trial], epochs)
        assert s.finished(["t1", "t2"]) == {"t1"}
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA application_id").fetchone()[0] == st.APPLICATION_ID
    assert con.execute("PRAGMA user_version").fetchone()[0] == st.SCHEMA_VERSION
    con.close()
    with st.Store(path, create=False) as s:
        (t,) = s.trials("smoke")
        assert t.meta["status"] == "finished" and t.module_names[2] == "distract0"
        np.testing.assert_array_equal(t.achievable, [True, True, False])
        np.testing.assert_allclose(t.epochs["eval_success"][:, 0], [0.0, 0.1, 0.2])
        assert np.isnan(t.epochs["eval_success"][:, 2]).all()  # NaN survives as JSON null
        np.testing.assert_allclose(t.epochs["env_steps"], [100, 200, 300])
        assert "competence" not in t.epochs  # never recorded -> absent, not zeros


def test_rewrite_never_overwrites_a_finished_trial_and_running_never_demotes(tmp_path):
    trial, epochs = _rows()
    other_trial, other_epochs = _rows(epochs=4)  # same trial id, different data
    other_trial["env_steps"] = 12345
    for row in other_epochs:
        row["eval_success_mean"] = 0.9
    with st.Store(tmp_path / "r.sqlite") as s:
        s.mark_running([trial])
        assert s.write_results([trial], epochs) == set()
        assert s.write_results([other_trial], other_epochs) == {"t1"}  # skipped, reported
        s.mark_running([other_trial])
        assert s.count("trials") == 1 and s.count("epochs") == 3
        assert s.finished(["t1"]) == {"t1"}
        (t,) = s.trials()
        assert t.meta["env_steps"] == trial["env_steps"]
        np.testing.assert_allclose(t.epochs["eval_success_mean"], [0.0, 0.1, 0.2])


def test_a_running_trial_is_replaced_by_its_finished_rows(tmp_path):
    trial, epochs = _rows()
    with st.Store(tmp_path / "r.sqlite") as s:
        s.mark_running([{**trial, "env_steps": None}])
        s.write_results([trial], epochs)
        (t,) = s.trials()
        assert t.meta["status"] == "finished" and t.meta["env_steps"] == trial["env_steps"]


def test_failed_write_leaves_nothing(tmp_path):
    trial, epochs = _rows()
    epochs[-1]["trial_id"] = None  # violates NOT NULL mid-transaction
    with st.Store(tmp_path / "r.sqlite") as s:
        with pytest.raises(sqlite3.IntegrityError):
            s.write_results([trial], epochs)
        assert s.count("trials") == 0 and s.count("epochs") == 0


def test_foreign_sqlite_file_is_refused_unmodified(tmp_path):
    path = tmp_path / "other.sqlite"
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE x (a)")
    con.commit()
    con.close()
    before = _sha(path)
    with pytest.raises(st.StoreError, match="not a curious_bench results store"):
        st.Store(path)
    assert _sha(path) == before


def test_non_sqlite_file_is_refused_unmodified(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("my precious notes\n")
    with pytest.raises(st.StoreError, match="not an SQLite file"):
        st.Store(path)
    assert path.read_text() == "my precious notes\n"


def test_newer_schema_is_refused(tmp_path):
    path = tmp_path / "r.sqlite"
    st.Store(path).close()
    con = sqlite3.connect(path)
    con.execute(f"PRAGMA user_version = {st.SCHEMA_VERSION + 1}")
    con.commit()
    con.close()
    with pytest.raises(st.StoreError, match="schema version"):
        st.Store(path)


def test_missing_directory_is_a_clear_error(tmp_path):
    with pytest.raises(st.StoreError, match="no such directory"):
        st.Store(tmp_path / "nope" / "r.sqlite")


def test_odd_characters_in_the_path(tmp_path):
    path = tmp_path / "a?b#c%41.sqlite"  # would end the read-only URI's path if not escaped
    trial, epochs = _rows()
    with st.Store(path) as s:
        s.write_results([trial], epochs)
    before = sorted(p.name for p in tmp_path.iterdir())
    with st.Store(path, create=False) as s:  # reopening checks the marks through the URI
        assert s.finished(["t1"]) == {"t1"}
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no stray file was created


def test_a_directory_is_not_a_store(tmp_path):
    with pytest.raises(st.StoreError, match="is a directory"):
        st.Store(tmp_path)


def test_scalars_json_writes_nan_as_null():
    text = st.scalars_json({"a": 1.5, "b": float("nan"), "c": float("inf")})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"invalid JSON {c}")) == \
        {"a": 1.5, "b": None, "c": None}


def test_other_scalars_are_read_back_under_their_names(tmp_path):
    trial, epochs = _rows(epochs=2)
    epochs[0]["metrics_json"] = st.scalars_json({"critic_loss": 0.5, "q_mean": float("nan")})
    epochs[1]["metrics_json"] = st.scalars_json({"critic_loss": 0.25})
    with st.Store(tmp_path / "r.sqlite") as s:
        s.write_results([trial], epochs)
        (t,) = s.trials()
    np.testing.assert_array_equal(t.epochs["critic_loss"], [0.5, 0.25])
    assert np.isnan(t.epochs["q_mean"]).all()  # NaN when written, missing in epoch 2
