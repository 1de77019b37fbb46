"""Compare the trials two results stores share: bitwise, or else statistically, cell by cell.

    curious-bench compare A.sqlite B.sqlite [--protocol quick] [--margin 0.1] [--bitwise]

A trial's id hashes its whole config, so a trial id in both stores is the same experiment. On
the same CPU kind and library versions the program computes the same bits, so its epochs agree
in every recorded number (wall times aside): the check that a refactor left results as they
were (`--bitwise` makes any other outcome an error). On another CPU kind (XLA:CPU rounds
differently with and without AVX-512) or a GPU, the same seeds follow other trajectories from
the first epochs on, and the question becomes whether the two sets of seeds agree as samples.
Per cell, the two stores' seeds are then compared on final success and AUC (the leaderboard's
measures) by an equivalence test: the paired mean difference B - A (seed s in A against seed
s in B) has a 90 % Student-t CI inside (-margin, +margin), which is the two one-sided t-tests
(TOST) at alpha 0.05. The default margin, 0.1, is the SPEC's half-width of one evaluation's own
95 % CI at 95 rollouts. Each cell is one of four verdicts: bitwise; consistent (every CI inside
the band); different (a CI wholly outside it); or undecided (a CI across its edge: too few seeds
to tell), with the smallest margin its seeds show and how many seeds, at the spread seen, would
show the stated one. Only "different" exits 1. Read-only: neither store is changed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import pathlib
import sqlite3
from collections import defaultdict

import numpy as np
from scipy import stats as sps

from curious_bench import protocol as protocol_
from curious_bench import stats
from curious_bench.core.errors import UserError
from curious_bench.store import OLD_COLUMNS, read_only_uri  # OLD_COLUMNS: schemas 1-2's names

FIELDS = ("env_steps", "eval_success_mean", "eval_success_json", "competence_json", "lp_json",
          "selector_probs_json", "metrics_json")
MARGIN = 0.1
CONFIDENCE = 0.90  # a 90 % CI inside the band is TOST at alpha 0.05


@dataclasses.dataclass(frozen=True)
class Trial:
    cell: tuple[str, int, str, str, str]  # (protocol, version, cell id, task, agent)
    seed: int
    epochs: dict[int, tuple]  # epoch -> FIELDS

    def curve(self) -> tuple[np.ndarray, np.ndarray]:
        """(env steps, mean eval success) per epoch, in epoch order."""
        rows = [self.epochs[e] for e in sorted(self.epochs)]
        return np.array([r[0] for r in rows], float), np.array([r[1] for r in rows], float)

    def final(self) -> float:
        return float(self.curve()[1][-1])

    def auc(self) -> float:
        steps, success = self.curve()
        return float(stats.auc(success, steps))


def _finished_rows(con: sqlite3.Connection, protocol: str | None) -> list[tuple]:
    old = con.execute("PRAGMA user_version").fetchone()[0] < 3
    columns = [OLD_COLUMNS.get(f, f) if old else f for f in FIELDS]
    query = ("SELECT t.trial_id, t.config_json, t.protocol, t.protocol_version, t.cell_id, "
             f"t.task, t.agent, t.seed, e.epoch, {', '.join('e.' + c for c in columns)} "
             "FROM epochs e JOIN trials t USING (trial_id) WHERE t.status = 'finished'")
    return con.execute(query + (" AND t.protocol = ?" if protocol else ""),
                       [protocol] if protocol else []).fetchall()


def read(path: str, protocol: str | None, backend: str | None = None) -> dict[str, Trial]:
    """The finished trials of a store, by trial id (opened read-only; any schema version); with
    `backend`, only its trials on that physics backend, each by the id it has on MJX (its
    config without the backend), so that one experiment on two backends pairs up."""
    if not pathlib.Path(path).is_file():
        raise UserError(f"no results store at {path}")
    try:
        with contextlib.closing(sqlite3.connect(read_only_uri(path), uri=True)) as con:
            rows = _finished_rows(con, protocol)
    except sqlite3.Error as e:
        raise UserError(f"cannot read {path} as a results store: {e}") from None
    trials: dict[str, Trial] = {}
    for tid, config, proto, version, cid, task, agent, seed, epoch, *values in rows:
        if backend is not None:
            config = json.loads(config)
            if protocol_.backend_of(config) != backend:
                continue
            config["task"]["config"].pop("backend", None)
            tid = protocol_.digest(config)
        trial = trials.setdefault(tid, Trial((proto, int(version), cid, task, agent), int(seed),
                                             {}))
        trial.epochs[int(epoch)] = tuple(values)
    return trials


@dataclasses.dataclass(frozen=True)
class Measure:
    """B - A on one measure over a cell's seeds: the mean paired difference and its CI."""

    name: str
    mean: float
    low: float
    high: float
    sd: float = np.nan  # of the paired differences
    n: int = 0  # seeds

    def within(self, margin: float) -> bool:
        return -margin < self.low and self.high < margin

    def outside(self, margin: float) -> bool:
        return self.low >= margin or self.high <= -margin

    def shown_margin(self) -> float:
        """The smallest margin this CI lies inside."""
        return max(abs(self.low), abs(self.high))

    def seeds_for(self, margin: float, most: int = 10_000) -> int | None:
        """Seeds that would put the CI inside +-`margin` if the mean and spread stayed as
        seen (None: not with any number, the mean itself being at least the margin)."""
        if abs(self.mean) >= margin or not np.isfinite(self.sd):
            return None
        for n in range(max(self.n, 2), most + 1):
            half = sps.t.ppf((1 + CONFIDENCE) / 2, n - 1) * self.sd / np.sqrt(n)
            if abs(self.mean) + half < margin:
                return n
        return None

    def __str__(self) -> str:
        return f"{self.name} {self.mean:+.3f} [{self.low:+.3f}, {self.high:+.3f}]"


def paired_difference(name: str, a: list[float], b: list[float]) -> Measure:
    """Mean of b - a with its `CONFIDENCE` Student-t CI (a zero-width CI where every
    difference is the same, NaN where fewer than 2 seeds)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    if d.size < 2:
        return Measure(name, float(d.mean()) if d.size else np.nan, np.nan, np.nan, n=d.size)
    if np.all(d == d[0]):
        return Measure(name, float(d[0]), float(d[0]), float(d[0]), 0.0, d.size)
    low, high = sps.ttest_1samp(d, 0.0).confidence_interval(CONFIDENCE)
    return Measure(name, float(d.mean()), float(low), float(high), float(d.std(ddof=1)), d.size)


BITWISE, CONSISTENT, DIFFERENT, UNDECIDED = "bitwise", "consistent", "different", "undecided"


@dataclasses.dataclass(frozen=True)
class CellComparison:
    protocol: str
    version: int
    task: str
    agent: str
    seeds: int
    epochs: int
    differing_epochs: int
    largest: tuple[float, int, int]  # (|difference| of mean eval success, seed, epoch)
    measures: tuple[Measure, ...]

    @property
    def bitwise(self) -> bool:
        return self.differing_epochs == 0

    def consistent(self, margin: float) -> bool:
        return self.bitwise or all(m.within(margin) for m in self.measures)

    def verdict(self, margin: float) -> str:
        if self.bitwise:
            return BITWISE
        if self.consistent(margin):
            return CONSISTENT
        if any(m.outside(margin) for m in self.measures):
            return DIFFERENT
        return UNDECIDED

    def line(self, margin: float) -> str:
        head = (f"{self.protocol} v{self.version} {self.task} {self.agent}: {self.seeds} seeds, "
                f"{self.epochs} epochs: ")
        verdict = self.verdict(margin)
        if verdict == BITWISE:
            return head + BITWISE
        size, seed, epoch = self.largest
        text = {CONSISTENT: f"consistent within +-{margin:g}",
                DIFFERENT: f"different: outside +-{margin:g}"}.get(verdict)
        if verdict == UNDECIDED:
            shown = max(m.shown_margin() for m in self.measures)
            need = [m.seeds_for(margin) for m in self.measures if not m.within(margin)]
            text = (f"undecided at +-{margin:g}: these seeds show +-{shown:.3f}; "
                    + (f"about {max(need)} seeds would show +-{margin:g} at this spread"
                       if all(n is not None for n in need) else
                       f"no number of seeds would show +-{margin:g} (a mean difference is that "
                       "large)"))
        return (head + f"{self.differing_epochs} epochs differ; largest difference in mean eval "
                f"success {size:.3f} (seed {seed}, epoch {epoch}); B - A, "
                f"{CONFIDENCE:.0%} CI: {', '.join(map(str, self.measures))}: {text}")


def compare_cell(pairs: list[tuple[Trial, Trial]]) -> CellComparison:
    """One cell's trials, each as (A's, B's) copy of the same trial id."""
    (proto, version, _, task, agent) = pairs[0][0].cell
    keys = [(a, b, e) for a, b in pairs for e in sorted(a.epochs.keys() & b.epochs.keys())]
    differing = [(a, b, e) for a, b, e in keys if a.epochs[e] != b.epochs[e]]
    largest = max(((abs(a.epochs[e][1] - b.epochs[e][1]), a.seed, e) for a, b, e in differing),
                  default=(0.0, -1, -1))
    measures = tuple(paired_difference(name, [getattr(a, name)() for a, _ in pairs],
                                       [getattr(b, name)() for _, b in pairs])
                     for name in ("final", "auc"))
    return CellComparison(proto, version, task, agent, len(pairs), len(keys) // max(len(pairs), 1),
                          len(differing), largest, measures)


def compare(path_a: str, path_b: str, protocol: str | None = None,
            backends: tuple[str, str] | None = None) -> list[CellComparison]:
    """Per (protocol, version, task, agent) that the stores share trials of (the same id in
    both), its comparison over all those seeds, whichever cells (seed groups) ran them; with
    `backends` (A's, B's), A's trials on the first against B's same experiments on the second."""
    a, b = (read(path_a, protocol, backends and backends[0]),
            read(path_b, protocol, backends and backends[1]))
    cells: dict[tuple, list[tuple[Trial, Trial]]] = defaultdict(list)
    for tid in sorted(a.keys() & b.keys()):
        protocol_, version, _, task, agent = a[tid].cell
        cells[(protocol_, version, task, agent)].append((a[tid], b[tid]))
    return [compare_cell(sorted(pairs, key=lambda p: p[0].seed))
            for _, pairs in sorted(cells.items())]


def report(path_a: str, path_b: str, protocol: str | None = None, margin: float = MARGIN,
           bitwise: bool = False,
           backends: tuple[str, str] | None = None) -> tuple[list[str], int]:
    """(lines to print, exit status): with `bitwise`, 0 when every shared cell is bitwise;
    without, 1 when any cell is different, 0 otherwise (undecided cells lack seeds, not
    agreement); a store pair with nothing shared is an error."""
    if not 0 < margin < 1:
        raise UserError(f"--margin must be in (0, 1), got {margin:g}")
    cells = compare(path_a, path_b, protocol, backends)
    if not cells:
        raise UserError(f"{path_a} and {path_b} share no finished trial"
                        + (f" of protocol {protocol!r}" if protocol else ""))
    lines = [c.line(margin) for c in cells]
    verdicts = [c.verdict(margin) for c in cells]
    count = {v: verdicts.count(v) for v in (BITWISE, CONSISTENT, DIFFERENT, UNDECIDED)}
    trials = sum(c.seeds for c in cells)
    lines.append(f"{len(cells)} shared cells, {trials} trials: {count[BITWISE]} bitwise, "
                 f"{count[CONSISTENT]} consistent within +-{margin:g}, {count[DIFFERENT]} "
                 f"different, {count[UNDECIDED]} undecided")
    ok = count[BITWISE] == len(cells) if bitwise else count[DIFFERENT] == 0
    return lines, 0 if ok else 1
