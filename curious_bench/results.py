"""The results model: trials grouped by what makes them comparable (`Key`: protocol, version,
budget, task, physics, agent), each group summarised into a `Row` (final and AUC success with
CIs, per-module success, times to competence), marked against a baseline agent (exact
one-tailed Mann-Whitney U over seeds) and tested on its protocol's pre-registered primary
measure. Views (`leaderboard`, `scaling`, `learnability`) render it; nothing here draws or
writes files.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter, defaultdict
from typing import NamedTuple

import numpy as np

from curious_bench import stats
from curious_bench.core.errors import UserError
from curious_bench.protocol import (
    DEFAULT_BASELINE,
    PrimaryMeasure,
    backend_of,
    budget_digest,
    get_protocol,
    list_protocols,
)
from curious_bench.store import Trial

NO_BASELINE = stats.NO_BASELINE

class Key(NamedTuple):
    """What makes trials comparable (and one leaderboard row)."""

    protocol: str
    version: int
    budget: str  # `protocol.budget_digest` of the trial's TrainConfig
    task: str
    backend: str  # the physics it ran on (`protocol.backend_of`)
    agent: str


def row_key(row) -> Key:
    return Key(*(getattr(row, f) for f in Key._fields))


@dataclasses.dataclass
class Row:
    protocol: str
    version: int
    budget: str
    task: str
    backend: str
    agent: str
    seeds: int
    final: float
    final_ci: float
    final_iqm: float
    final_iqm_ci: tuple[float, float]
    auc: float
    auc_ci: float
    modules: dict[str, float]  # final success per achievable module, mean over seeds
    env_steps: int
    wall_time: float  # the row's cells' wall times summed (each cell: all its seeds, compile)
    device: str
    # Time to competence per (module, threshold): (median env steps over seeds, censored, mark),
    # and the interquartile range over seeds (a censored seed counted at its budget, so a
    # quartile at the budget is only a lower bound).
    times: dict[tuple[str, float], tuple[float, bool, str]] = dataclasses.field(
        default_factory=dict)
    time_quartiles: dict[tuple[str, float], tuple[float, float]] = dataclasses.field(
        default_factory=dict)
    final_mark: str = ""
    auc_mark: str = ""
    # One-tailed exact Mann-Whitney p against the baseline, each direction: (better, worse).
    # NaN where there is nothing to compare (the baseline itself, no baseline, no finite value).
    final_p: tuple[float, float] = (math.nan, math.nan)
    auc_p: tuple[float, float] = (math.nan, math.nan)
    # Per (module, threshold): (p that the time is shorter, p that it is longer).
    time_p: dict[tuple[str, float], tuple[float, float]] = dataclasses.field(
        default_factory=dict)
    failed_epochs: tuple[int, ...] = ()  # seeds whose training diverged: the epoch of each
    # The protocol's pre-registered primary measure (`protocol.PrimaryMeasure`), where it has
    # one: its name, the median over seeds (env steps, censored), and on the measure's agent
    # row the p of its test (earlier, later than the measure's baseline).
    primary: str = ""
    primary_time: tuple[float, bool] = (math.nan, False)
    primary_p: tuple[float, float] = (math.nan, math.nan)
    # On the tested row: whether both agents have finished exactly the seeds the protocol
    # declares (the rule of `scaling.primary_tests` too), so that the test is the pre-registered
    # look and not one on part of the data, or on more.
    primary_complete: bool = False


FAILED = "failed"  # the mark of a row whose every seed diverged


def key_of(t: Trial) -> Key:
    config = json.loads(t.meta["config_json"])
    return Key(t.meta["protocol"], int(t.meta["protocol_version"]),
               budget_digest(config["train"]), t.meta["task"], backend_of(config),
               t.meta["agent"])


def group(trials: list[Trial]) -> dict[Key, list[Trial]]:
    """Trials by `Key`; a seed that appears twice in one group (two configs that differ in
    something the key does not name, e.g. an agent changed without a version bump) is refused."""
    out: dict[Key, list[Trial]] = defaultdict(list)
    for t in trials:
        out[key_of(t)].append(t)
    for key, members in out.items():
        seeds = [int(t.meta["seed"]) for t in members]
        repeated = sorted({s for s in seeds if seeds.count(s) > 1})
        if repeated:
            ids = [t.meta["trial_id"] for t in members if int(t.meta["seed"]) == repeated[0]]
            raise UserError(
                f"{key.protocol} v{key.version} (budget {key.budget}), {key.task}, {key.agent}: "
                f"seed {repeated[0]} appears in {len(ids)} trials ({', '.join(ids)}) whose "
                "configs differ (a task or agent changed without a protocol version bump?); "
                "use separate stores or bump the protocol version")
    return dict(out)


def _final(t: Trial) -> float:
    return float(t.epochs["eval_success_mean"][-1])


def _auc(t: Trial) -> float:
    return float(stats.auc(t.epochs["eval_success_mean"], t.epochs["env_steps"]))


def competence_times(trials: list[Trial], threshold: float) -> dict[str, stats.Censored]:
    """Per achievable module: its time to `threshold` over the seeds, (seeds,) arrays each."""
    first = trials[0]
    return {first.module_names[m]: stats.seeds_time_to_competence(trials, first.module_names[m],
                                                                   threshold)
            for m in np.flatnonzero(first.achievable)}


def devices(trials: list[Trial]) -> str:
    """The device a row's trials ran on, or each device with its number of seeds where they
    differ (seeds run on other CPU kinds are the same trials with other floats)."""
    counts = Counter(t.meta["device"] or "unknown device" for t in trials)
    if len(counts) == 1:
        return next(iter(counts))
    return "; ".join(f"{device} ({n} seed{'s' if n > 1 else ''})"
                     for device, n in counts.items())


def summarize(key: Key, trials: list[Trial], failed: list[Trial] = ()) -> Row:
    """The row of a group's finished trials; its `failed` (diverged) seeds count in its cost."""
    finals, aucs = [_final(t) for t in trials], [_auc(t) for t in trials]
    first = trials[0]
    names = first.module_names
    achievable = np.flatnonzero(first.achievable)  # distractors are never evaluated (NaN)
    per_module = np.nanmean(np.stack([t.epochs["eval_success"][-1, achievable] for t in trials]),
                            axis=0)  # a module a seed never evaluated does not count as NaN
    modules = {names[m]: float(v) for m, v in zip(achievable, per_module)}
    measured = {(name, threshold): c for threshold in stats.COMPETENCE_THRESHOLDS
                for name, c in competence_times(trials, threshold).items()}
    times = {k: (*stats.median_time(*c), "") for k, c in measured.items()}
    quartiles = {k: stats.quartiles(c.steps) for k, c in measured.items()}
    return Row(*key, seeds=len(trials), final=float(np.mean(finals)), times=times,
               time_quartiles=quartiles,
               final_ci=float(stats.seed_ci(finals)[1]), final_iqm=stats.iqm(finals),
               final_iqm_ci=stats.iqm_ci(finals), auc=float(np.mean(aucs)),
               auc_ci=float(stats.seed_ci(aucs)[1]), modules=modules,
               env_steps=int(first.meta["env_steps"] or 0),
               wall_time=cells_wall_time([*trials, *failed]), device=devices([*trials, *failed]),
               failed_epochs=diverged_epochs(failed))


def mark_against(rows: list[Row], groups: dict[Key, list[Trial]], baseline: str) -> None:
    """Significance marks of each row against the baseline agent in the same group."""
    for row in rows:
        key = row_key(row)
        base = groups.get(key._replace(agent=baseline))
        if row.agent == baseline:
            row.final_mark = row.auc_mark = "baseline"
        elif base is None:
            row.final_mark = row.auc_mark = NO_BASELINE
        else:
            mine = groups[key]
            row.final_mark = stats.mark([_final(t) for t in mine], [_final(t) for t in base])
            row.auc_mark = stats.mark([_auc(t) for t in mine], [_auc(t) for t in base])
            row.final_p = _pvalues([_final(t) for t in mine], [_final(t) for t in base])
            row.auc_p = _pvalues([_auc(t) for t in mine], [_auc(t) for t in base])
            for threshold in stats.COMPETENCE_THRESHOLDS:
                theirs = competence_times(base, threshold)
                for name, c in competence_times(mine, threshold).items():
                    if name in theirs and (name, threshold) in row.times:
                        median, censored, _ = row.times[name, threshold]
                        row.times[name, threshold] = (median, censored,
                                                      stats.time_mark(c, theirs[name]))
                        if np.isfinite(c.steps).any() and np.isfinite(theirs[name].steps).any():
                            row.time_p[name, threshold] = stats.time_pvalues(*c, *theirs[name])


def registered_primary(protocol: str, version: int) -> PrimaryMeasure | None:
    """The primary measure of a registered protocol at that version (None for any other, and
    for a scaling study, whose test runs per point with a correction: `scaling.primary_tests`)."""
    if protocol not in list_protocols():
        return None
    try:
        registered = get_protocol(protocol, version)
    except UserError:  # a version no longer defined: it declared none that we know
        return None
    return None if registered.points else registered.primary


def primary_against(rows: list[Row], groups: dict[Key, list[Trial]]) -> None:
    """Each row's value of its protocol's primary measure, and the test on the agent's row,
    with whether both agents have finished exactly the protocol's seeds."""

    def finished(key: Key) -> set[int]:
        return {int(t.meta["seed"]) for t in groups.get(key, [])}

    for row in rows:
        key = row_key(row)
        measure = registered_primary(row.protocol, row.version)
        if measure is None or key not in groups:
            continue
        registered = get_protocol(row.protocol, row.version)
        since = registered.fault_env_steps if measure.since_fault else 0
        mine = stats.seeds_time_to_competence(groups[key], measure.modules, measure.threshold,
                                              since)
        row.primary, row.primary_time = measure.name, stats.median_time(*mine)
        base = groups.get(key._replace(agent=measure.baseline))
        if row.agent == measure.agent and base is not None:
            theirs = stats.seeds_time_to_competence(base, measure.modules, measure.threshold,
                                                    since)
            row.primary_p = stats.time_pvalues(*mine, *theirs)
            declared = set(registered.seeds)
            row.primary_complete = (finished(key) == declared
                                    == finished(key._replace(agent=measure.baseline)))


def _pvalues(mine: list[float], base: list[float]) -> tuple[float, float]:
    """(p that `mine` is better, p that it is worse), the tests behind the marks."""
    if not (np.isfinite(mine).any() and np.isfinite(base).any()):
        return (math.nan, math.nan)
    return stats.pvalues(mine, base)


def cells_wall_time(trials: list[Trial]) -> float:
    """What the trials cost: the wall time of each cell they ran in, once per cell, summed
    (a cell's trials each store the cell's wall time)."""
    per_cell = {t.meta["cell_id"]: t.meta["wall_time"] or 0.0 for t in trials}
    return float(sum(per_cell.values()))


def diverged_epochs(failed: list[Trial]) -> tuple[int, ...]:
    """The epochs at which a group's diverged seeds failed, in order."""
    return tuple(sorted(int(t.meta["failed_epoch"]) for t in failed))


def failed_row(key: Key, failed: list[Trial]) -> Row:
    """A group in which every seed diverged: no statistics, only that it failed."""
    nan = float("nan")
    return Row(*key, seeds=0, final=nan, final_ci=nan, final_iqm=nan, final_iqm_ci=(nan, nan),
               auc=nan, auc_ci=nan, modules={}, env_steps=0,
               wall_time=cells_wall_time(failed),
               device=devices(failed), final_mark=FAILED, auc_mark=FAILED,
               failed_epochs=diverged_epochs(failed))


def build_rows(trials: list[Trial], baseline: str = DEFAULT_BASELINE,
               failed: list[Trial] = ()) -> list[Row]:
    """One row per group of finished trials (marked against `baseline`), and one per group of
    failed trials only; every row lists the epochs at which its failed seeds diverged."""
    groups, failed_groups = group(trials), group(list(failed))
    rows = [summarize(k, v, failed_groups.get(k, [])) for k, v in sorted(groups.items())]
    mark_against(rows, groups, baseline)
    primary_against(rows, groups)
    rows += [failed_row(k, v) for k, v in failed_groups.items() if k not in groups]
    rows.sort(key=row_key)
    return rows
