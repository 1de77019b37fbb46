"""The results store: one SQLite file (standard library), one writer (the driver process).

Our files carry `PRAGMA application_id = APPLICATION_ID` and `PRAGMA user_version =
SCHEMA_VERSION`. Opening anything else (a foreign SQLite database, a non-SQLite file, a newer
schema) raises `StoreError` before a single byte is written. Every write is one transaction, and
rows are keyed (trial id; trial id + epoch), so a rerun never duplicates; an ended trial
(finished or failed) is never overwritten (a later write of it is skipped and reported).
A store of an older schema (1: no failed status; 1-2: three epochs columns named otherwise) is
read as it is and upgraded in place (one transaction, every row kept) the first time this
version writes to it.

Tables
  trials  one row per trial (task x agent x seed): ids, protocol, config JSON, library versions,
          device, status ('running' | 'finished' | 'failed': diverged, at `failed_epoch`),
          wall/compile time, env steps, peak memory
  epochs  one row per trial and epoch: success per module, achievable mean, competence, LP,
          selection probabilities, env steps, wall time, other scalar metrics (JSON)
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sqlite3
import urllib.parse
from typing import Any, Iterable

import numpy as np

from curious_bench.core.errors import UserError

APPLICATION_ID = 0x43424E43  # "CBNC": curious_bench
SCHEMA_VERSION = 3
# Older schemas are read as they are and upgraded on the first write: 1 has no 'failed'
# status; 1 and 2 name three epochs columns otherwise (`OLD_COLUMNS`).
READABLE_VERSIONS = (1, 2, 3)
_SQLITE_MAGIC = b"SQLite format 3\x00"

_TRIALS = """
CREATE TABLE {name} (
  trial_id TEXT PRIMARY KEY, cell_id TEXT NOT NULL, protocol TEXT NOT NULL,
  protocol_version INTEGER NOT NULL, task TEXT NOT NULL, agent TEXT NOT NULL,
  seed INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('running', 'finished', 'failed')),
  config_json TEXT NOT NULL, versions_json TEXT, device TEXT, module_names_json TEXT,
  achievable_json TEXT, n_epochs INTEGER, wall_time REAL, compile_time REAL, env_steps INTEGER,
  peak_memory INTEGER, updated_at TEXT NOT NULL DEFAULT (datetime('now')),
  failed_epoch INTEGER
);
"""
_V1_TRIAL_COLUMNS = ("trial_id, cell_id, protocol, protocol_version, task, agent, seed, status, "
                     "config_json, versions_json, device, module_names_json, achievable_json, "
                     "n_epochs, wall_time, compile_time, env_steps, peak_memory, updated_at")
_SCHEMA = _TRIALS.format(name="trials") + """
CREATE TABLE epochs (
  trial_id TEXT NOT NULL REFERENCES trials(trial_id), epoch INTEGER NOT NULL,
  env_steps INTEGER, wall_time REAL, eval_success_mean REAL, eval_success_json TEXT,
  competence_json TEXT, lp_json TEXT, selector_probs_json TEXT, metrics_json TEXT,
  PRIMARY KEY (trial_id, epoch)
);
CREATE INDEX trials_by_cell ON trials(protocol, task, agent);
"""

TRIAL_FIELDS = ("trial_id", "cell_id", "protocol", "protocol_version", "task", "agent", "seed",
                "status", "config_json", "versions_json", "device", "module_names_json",
                "achievable_json", "n_epochs", "wall_time", "compile_time", "env_steps",
                "peak_memory", "failed_epoch")
ENDED = ("finished", "failed")  # a trial in either state is never run or written again
# One name per quantity from the training program's records to the store and back: a scalar
# record `x` is column `x`, a per-module record `x` (N,) is column `x_json`, and both come back
# in `Trial.epochs["x"]`; the other scalars are in `metrics_json`, back under their own names.
SCALAR_RECORDS = ("epoch", "env_steps", "eval_success_mean")
MODULE_RECORDS = ("eval_success", "competence", "lp", "selector_probs")
EPOCH_FIELDS = ("trial_id", *SCALAR_RECORDS, "wall_time",
                *(f"{k}_json" for k in MODULE_RECORDS), "metrics_json")
# Schemas 1-2 named three of those columns otherwise (renamed by the upgrade, read as they are).
OLD_COLUMNS = {"eval_success_mean": "success_mean", "eval_success_json": "success_json",
              "selector_probs_json": "probs_json"}


DEFAULT_STORE = "results/results.sqlite"  # where `curious-bench run` writes, unless told
DEFAULT_WORK_DIR = "results"  # checkpoints go under <work dir>/checkpoints/<cell id>/


class StoreError(UserError):
    """The file is not a curious_bench results store (or cannot be used as one)."""


def read_only_uri(path) -> str:
    """An SQLite URI that opens `path` read-only. Percent-encoded: '?', '#' or '%' in a file
    name would otherwise end the URI path (and open, or even create, some other file
    read-write)."""
    return f"file:{urllib.parse.quote(str(pathlib.Path(path).absolute()))}?mode=ro"


def _check_existing(path: pathlib.Path) -> int:
    """Refuse anything that is not ours without writing to it."""
    with open(path, "rb") as f:
        head = f.read(len(_SQLITE_MAGIC))
    if head != _SQLITE_MAGIC:
        raise StoreError(f"{path} is not a curious_bench results store (not an SQLite file)")
    con = sqlite3.connect(read_only_uri(path), uri=True)
    try:
        app_id = con.execute("PRAGMA application_id").fetchone()[0]
        version = con.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as e:
        raise StoreError(f"{path} is not a readable SQLite file ({e})") from None
    finally:
        con.close()
    if app_id != APPLICATION_ID:
        raise StoreError(f"{path} is an SQLite file but not a curious_bench results store "
                         f"(application_id {app_id}, expected {APPLICATION_ID})")
    if version not in READABLE_VERSIONS:
        raise StoreError(f"{path} has store schema version {version}; this curious_bench reads "
                         f"versions {', '.join(map(str, READABLE_VERSIONS))}")
    return version


@dataclasses.dataclass
class Trial:
    """One trial's metadata and its per-epoch records as arrays (leading axis: epochs)."""

    meta: dict[str, Any]
    epochs: dict[str, np.ndarray]

    @property
    def achievable(self) -> np.ndarray:
        return np.asarray(json.loads(self.meta["achievable_json"] or "[]"), bool)

    @property
    def module_names(self) -> list[str]:
        return json.loads(self.meta["module_names_json"] or "[]")


class Store:
    """Open (or create) a results store. Use as a context manager or call `close()`."""

    def __init__(self, path: str | pathlib.Path, *, create: bool = True):
        self.path = pathlib.Path(path)
        if self.path.is_dir():
            raise StoreError(f"{self.path} is a directory, not a results store file")
        exists = self.path.exists() and self.path.stat().st_size > 0
        self.version = SCHEMA_VERSION
        if exists:
            self.version = _check_existing(self.path)
        elif not create:
            raise StoreError(f"no results store at {self.path}")
        elif not self.path.parent.exists():
            raise StoreError(f"cannot create a store in {self.path.parent}: no such directory")
        try:
            self.con = sqlite3.connect(self.path, isolation_level=None)  # explicit transactions
        except sqlite3.OperationalError as e:
            raise StoreError(f"cannot open {self.path}: {e}") from None
        self.con.row_factory = sqlite3.Row
        self.con.execute("PRAGMA foreign_keys = ON")
        if not exists:
            self._create()

    def _create(self) -> None:
        try:  # one script, one transaction: a half-made store is never left behind
            self.con.executescript(f"BEGIN; PRAGMA application_id = {APPLICATION_ID}; "
                                   f"PRAGMA user_version = {SCHEMA_VERSION}; {_SCHEMA} COMMIT;")
        except sqlite3.OperationalError as e:
            raise StoreError(f"cannot write a store at {self.path}: {e}") from None

    def _upgrade(self) -> None:
        """An older schema is brought to this one before the first write, in one transaction
        with the version bump, every row kept. 1 -> 2: the trials table gains the 'failed'
        status and `failed_epoch` (SQLite cannot alter a CHECK, so the table is rebuilt and its
        rows copied). 2 -> 3: three epochs columns take their records' names (`OLD_COLUMNS`)."""
        if self.version == SCHEMA_VERSION:
            return
        steps = ""
        if self.version < 2:
            steps += (_TRIALS.format(name="trials_v2")
                      + f"; INSERT INTO trials_v2 ({_V1_TRIAL_COLUMNS}) SELECT "
                      f"{_V1_TRIAL_COLUMNS} FROM trials; DROP TABLE trials; ALTER TABLE "
                      "trials_v2 RENAME TO trials; CREATE INDEX trials_by_cell ON "
                      "trials(protocol, task, agent); ")
        steps += "".join(f"ALTER TABLE epochs RENAME COLUMN {old} TO {new}; "
                         for new, old in OLD_COLUMNS.items())
        self.con.execute("PRAGMA foreign_keys = OFF")  # epochs reference trials while it is rebuilt
        try:
            self.con.executescript(f"BEGIN IMMEDIATE; {steps}"
                                   f"PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;")
        except sqlite3.Error as e:
            if self.con.in_transaction:
                self.con.execute("ROLLBACK")
            raise StoreError(f"cannot upgrade {self.path} to store schema version "
                             f"{SCHEMA_VERSION}: {e}") from None
        finally:
            self.con.execute("PRAGMA foreign_keys = ON")
        self.version = SCHEMA_VERSION

    def transaction(self):
        self._upgrade()
        return _Transaction(self.con)

    def close(self) -> None:
        self.con.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- writes (the driver only) ------------------------------------------------------------
    def mark_running(self, rows: Iterable[dict]) -> None:
        """Record trials as started; an ended (finished or failed) trial is never demoted."""
        with self.transaction():
            for row in rows:
                row = {**row, "status": "running"}
                self.con.execute(
                    f"INSERT INTO trials ({', '.join(TRIAL_FIELDS)}) VALUES "
                    f"({', '.join('?' * len(TRIAL_FIELDS))}) ON CONFLICT(trial_id) DO NOTHING",
                    [row.get(k) for k in TRIAL_FIELDS])

    def write_results(self, trial_rows: Iterable[dict], epoch_rows: Iterable[dict]) -> set[str]:
        """Ended trials and all their epochs in one transaction: all land, or none. A row's
        status is 'finished' unless it says 'failed' (then with `failed_epoch`). Trials already
        ended in the store are left untouched (with their epochs); their ids are returned."""
        trial_rows, epoch_rows = list(trial_rows), list(epoch_rows)
        with self.transaction():
            kept = self.ended(row["trial_id"] for row in trial_rows)
            trial_rows = [row for row in trial_rows if row["trial_id"] not in kept]
            epoch_rows = [row for row in epoch_rows if row["trial_id"] not in kept]
            for row in trial_rows:
                status = row.get("status", "finished")
                if status not in ENDED or (status == "failed") != (row.get("failed_epoch")
                                                                   is not None):
                    raise ValueError(f"trial {row['trial_id']}: status {status!r} with "
                                     f"failed_epoch {row.get('failed_epoch')!r}")
                row = {**row, "status": status}
                self.con.execute(
                    f"INSERT OR REPLACE INTO trials ({', '.join(TRIAL_FIELDS)}) VALUES "
                    f"({', '.join('?' * len(TRIAL_FIELDS))})", [row.get(k) for k in TRIAL_FIELDS])
            self.con.executemany(
                f"INSERT OR REPLACE INTO epochs ({', '.join(EPOCH_FIELDS)}) VALUES "
                f"({', '.join('?' * len(EPOCH_FIELDS))})",
                [[row.get(k) for k in EPOCH_FIELDS] for row in epoch_rows])
        return kept

    # -- reads -------------------------------------------------------------------------------
    def _with_status(self, trial_ids: Iterable[str], statuses: tuple[str, ...]) -> set[str]:
        ids = list(trial_ids)
        if not ids:
            return set()
        rows = self.con.execute(
            f"SELECT trial_id FROM trials WHERE status IN ({', '.join('?' * len(statuses))}) "
            f"AND trial_id IN ({', '.join('?' * len(ids))})", [*statuses, *ids]).fetchall()
        return {r[0] for r in rows}

    def finished(self, trial_ids: Iterable[str]) -> set[str]:
        return self._with_status(trial_ids, ("finished",))

    def failed(self, trial_ids: Iterable[str]) -> set[str]:
        return self._with_status(trial_ids, ("failed",))

    def ended(self, trial_ids: Iterable[str]) -> set[str]:
        """Finished or failed: the trials a run skips."""
        return self._with_status(trial_ids, ENDED)

    def count(self, table: str) -> int:
        if table not in ("trials", "epochs"):
            raise ValueError(f"unknown table {table!r}")
        return self.con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]

    def trial_meta(self, protocol: str | None = None, status: str = "finished") -> list[dict]:
        query, args = "SELECT * FROM trials WHERE status = ?", [status]
        if protocol is not None:
            query, args = query + " AND protocol = ?", args + [protocol]
        rows = self.con.execute(query + " ORDER BY task, agent, seed", args).fetchall()
        return [{"failed_epoch": None, **dict(r)} for r in rows]  # v1 stores have no such column

    def trials(self, protocol: str | None = None, status: str = "finished") -> list[Trial]:
        """Trials with their epoch records (arrays), ordered by task, agent, seed. A failed
        trial's records end at the epoch where it diverged."""
        return [Trial(meta, self._epochs(meta["trial_id"]))
                for meta in self.trial_meta(protocol, status)]

    def _epochs(self, trial_id: str) -> dict[str, np.ndarray]:
        rows = self.con.execute("SELECT * FROM epochs WHERE trial_id = ? ORDER BY epoch",
                                [trial_id]).fetchall()
        def column(name: str) -> str:
            return OLD_COLUMNS.get(name, name) if self.version < 3 else name

        out: dict[str, np.ndarray] = {}
        for key in (*SCALAR_RECORDS, "wall_time"):
            out[key] = np.asarray([r[column(key)] for r in rows], float)
        for key in MODULE_RECORDS:
            field = column(f"{key}_json")
            values = [json.loads(r[field]) if r[field] else None for r in rows]
            if values and all(v is not None for v in values):
                out[key] = np.asarray(values, float)  # JSON null -> NaN
        # The other per-epoch scalars (losses, Q, train success, ...) under their own names
        metrics = [json.loads(r["metrics_json"]) if r["metrics_json"] else {} for r in rows]
        for name in dict.fromkeys(k for m in metrics for k in m):
            if name not in out:
                out[name] = np.asarray([m.get(name) for m in metrics], float)  # None -> NaN
        return out


class _Transaction:
    """BEGIN IMMEDIATE ... COMMIT, rolled back on any exception."""

    def __init__(self, con: sqlite3.Connection):
        self.con = con

    def __enter__(self):
        if not self.con.in_transaction:
            self.con.execute("BEGIN IMMEDIATE")
            self.owner = True
        else:
            self.owner = False
        return self.con

    def __exit__(self, exc_type, *exc):
        if not self.owner:
            return False
        if exc_type is None:
            self.con.execute("COMMIT")
        elif self.con.in_transaction:
            self.con.execute("ROLLBACK")
        return False


def to_json(x: Any) -> str | None:
    """Arrays as JSON with NaN as null (valid JSON, read back as NaN)."""
    if x is None:
        return None
    arr = np.asarray(x, float)
    return json.dumps([None if not np.isfinite(v) else float(v) for v in arr.ravel()]
                      if arr.ndim else (None if not np.isfinite(arr) else float(arr)))


def scalars_json(values: dict[str, float]) -> str:
    """A dict of scalars as JSON with NaN/inf as null (`json.dumps` would write invalid NaN)."""
    return json.dumps({k: float(v) if np.isfinite(v) else None for k, v in values.items()})


def check_writable(out_dir: pathlib.Path, what: str = "output directory") -> None:
    """A clear one-line error before any work when `out_dir` (the `what`) cannot be written."""
    out_dir = pathlib.Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise UserError(f"cannot write to {what} {out_dir}: {e.strerror or e}") from None
