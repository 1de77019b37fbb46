"""Leaderboard tables (Markdown, CSV, HTML with embedded figures) from the results store: the
views of the results model (`curious_bench.results`).

One row per (protocol, protocol version, budget, task, agent): trials are only comparable within
one protocol version and one budget (the budget's short hash tells apart runs with overridden
budgets), and a group may hold each seed once. A row has final and area-under-curve achievable
success (mean over seeds with a 95 % Student-t CI, and the IQM with a bootstrap CI), final
success per achievable module, seeds, env steps per seed, the wall time of its cells, device, and
significance marks against a baseline agent (one-tailed Mann-Whitney U at alpha = 0.01 over
seeds: ▲ better, ▼ worse, no mark: no significant difference, n/a: too few seeds to ever reach
alpha, no baseline: the baseline has no trials in that group). Trials whose training diverged
(stored as failed) are counted and shown as failed, with the epoch, never as 0 success; the
statistics are over the finished seeds. The per-epoch records behind the tables are written as
`records.csv`.
"""

from __future__ import annotations

import html
import math
import pathlib
from collections import Counter, defaultdict
from typing import NamedTuple

import numpy as np

from curious_bench import fault, figures, stats
from curious_bench.core.errors import UserError
from curious_bench.protocol import DEFAULT_BASELINE, get_protocol
from curious_bench.results import (
    NO_BASELINE,
    Key,
    Row,
    build_rows,
    group,
    registered_primary,
    row_key,
)
from curious_bench.store import Store, Trial, check_writable
from curious_bench.tables import compact_table, csv_text, markdown_table

DEFAULT_OUT = "leaderboard"


def primary_markdown(rows: list[Row]) -> list[str]:
    """One sentence per tested primary measure: the two medians, p, and the verdict."""
    lines = []
    for row in rows:
        measure = registered_primary(row.protocol, row.version)
        if measure is None or not np.isfinite(row.primary_p[0]):
            continue
        base = next(r for r in rows
                    if row_key(r) == row_key(row)._replace(agent=measure.baseline))
        verdict = ("significant" if row.primary_p[0] < measure.alpha else "not significant")
        verdict += f" at alpha = {measure.alpha}"
        if not row.primary_complete:
            seeds = len(get_protocol(row.protocol, row.version).seeds)
            verdict = (f"not the pre-registered look, which needs both agents to have finished "
                       f"exactly the protocol's {seeds} seeds")
        lines += [f"- {row.protocol} v{row.version}, {row.task}: **{measure.name}**, "
                  f"`{row.agent}` {stats.format_time(*row.primary_time)} vs `{base.agent}` "
                  f"{stats.format_time(*base.primary_time)} (median env steps over "
                  f"{row.seeds} vs {base.seeds} seeds); one-tailed exact Mann-Whitney p = "
                  f"{row.primary_p[0]:.2g} that `{row.agent}` is earlier: {verdict}."]
    if lines:
        lines = ["## Pre-registered primary measures", "",
                 "Declared with the protocol before its first run, looked at once "
                 "(`curious_bench/protocol.py`, `notes/`).", "", *lines, ""]
    return lines


def _seeds(row: Row) -> str:
    """'5', or '3 + 2 failed (diverged at epochs 4, 7)'."""
    if not row.failed_epochs:
        return str(row.seeds)
    return (f"{row.seeds} + {len(row.failed_epochs)} failed (diverged at epoch"
            f"{'s' if len(row.failed_epochs) > 1 else ''} "
            f"{', '.join(map(str, row.failed_epochs))})")


# -- table formats -----------------------------------------------------------------------------
COLUMNS = ("protocol", "budget", "task", "physics", "agent", "seeds", "final success",
           "final IQM [95% CI]", "AUC success", "per-module final success",
           "time to 0.5 / 0.9 success per module (median env steps)", "env steps/seed",
           "wall time (s, the row's cells summed, incl. compile)", "device")


# What "Every row" shows on the page; leaderboard.csv holds all of COLUMNS' numbers.
SHORT_COLUMNS = tuple(c for c in COLUMNS if c not in ("final IQM [95% CI]",
                                                      "per-module final success"))
READING = "How to read these tables"  # the notes' heading (and its anchor)


def notes(baseline: str) -> list[str]:
    """What the numbers and marks in the tables mean: one bullet per quantity."""
    return [
        f"- **final, AUC**: achievable-module eval success at the last epoch and its area under "
        f"the curve over env steps; mean over seeds ± the {stats.SEED_CI} (t(0.975, n - 1) "
        "standard errors). IQM: the interquartile mean with a percentile-bootstrap 95 % CI.",
        "- **Time to 0.5 / 0.9**: the env steps (per seed) at which a module's eval success "
        "first reached the level, median over seeds; `>N`: censored, half the seeds or more "
        "never reached it within the N env steps of the run.",
        f"- **Marks** against `{baseline}` in the same protocol, version, budget and task: "
        f"exact one-tailed Mann-Whitney U over seeds, each direction at alpha = {stats.ALPHA}, "
        f"so a mark is a two-sided test at {2 * stats.ALPHA:g}. ▲ better, ▼ worse, no mark: no "
        f"significant difference; {stats.NOT_TESTABLE}: too few seeds for alpha = "
        f"{stats.ALPHA} (even complete separation gives p >= alpha: 3 vs 3 seeds gives at best "
        f"p = {stats.min_pvalue(3, 3):.2f}); {NO_BASELINE}: `{baseline}` has no trials there. "
        "Times are compared the same way (lower is better), a censored time counting as later "
        "than every observed one and tied with the other censored ones.",
        "- **Exact p-values**: `leaderboard.csv` gives the one-tailed p of each test, both "
        "directions (`final_p_better`, `final_p_worse`, `auc_p_better`, `auc_p_worse`, and per "
        "module and threshold `t50_<module>_p_earlier`, `..._p_later`).",
        "- **Budget**: a hash of the training budget; rows with different hashes are different "
        "runs. **Wall time**: what the row cost, the wall times of the cells its trials ran in "
        "summed (a cell's seeds run vmapped in one program), compilation included."]


def _with_mark(text: str, mark: str) -> str:
    return f"{text} {mark}" if mark and mark != "baseline" else text


def _time(row: Row, module: str, threshold: float) -> str:
    """'24k ▲', '>80k': a time's mark is shown only when it is a difference (the row's final
    and AUC cells already say when a group cannot be tested or has no baseline)."""
    if (module, threshold) not in row.times:
        return ""
    median, censored, mark = row.times[module, threshold]
    return _with_mark(stats.format_time(median, censored), mark if mark in "▲▼" else "")


def _times(row: Row, modules) -> str:
    return ", ".join(f"{m} {_time(row, m, 0.5)} / {_time(row, m, 0.9)}" for m in modules)


def _cells(row: Row) -> list[str]:
    if row.seeds == 0:
        return [f"{row.protocol} v{row.version}", row.budget, row.task, row.backend, row.agent,
                _seeds(row), "failed: every seed diverged", "", "", "", "", "",
                f"{row.wall_time:.1f}", row.device]
    lo, hi = row.final_iqm_ci
    final = f"{row.final:.3f} ± {row.final_ci:.3f}" + (f" {row.final_mark}"
                                                        if row.final_mark else "")
    auc = f"{row.auc:.3f} ± {row.auc_ci:.3f}" + (f" {row.auc_mark}" if row.auc_mark else "")
    modules = ", ".join(f"{k} {v:.2f}" for k, v in row.modules.items())
    return [f"{row.protocol} v{row.version}", row.budget, row.task, row.backend, row.agent,
            _seeds(row), final,
            f"{row.final_iqm:.3f} [{lo:.3f}, {hi:.3f}]", auc, modules,
            _times(row, row.modules), str(row.env_steps), f"{row.wall_time:.1f}", row.device]


# -- the headline: agent x task for each protocol's latest version -------------------------------
class Headline(NamedTuple):
    title: str
    agents: list[str]
    rows: list[tuple[str, list[list[str]]]]  # (task, per agent: the cell's lines)


def _learned(rows: list[Row]) -> list[str]:
    """Modules whose median seed reached 0.5 success for some agent: the ones worth a column."""
    names = dict.fromkeys(m for r in rows for m in r.modules)
    return [m for m in names
            if any((m, 0.5) in r.times and np.isfinite(r.times[m, 0.5][0])
                   and not r.times[m, 0.5][1] for r in rows)]


def _headline_cell(row: Row | None, learned: list[str], seeds: int) -> list[str]:
    """An agent's cell; `seeds`: the count its task's label gives (a row with fewer says so)."""
    if row is None:
        return ["—"]
    if row.seeds == 0:
        return [f"failed: all {len(row.failed_epochs)} seeds diverged"]
    parts = [f"final {_with_mark(f'{row.final:.2f} ± {row.final_ci:.2f}', row.final_mark)}",
             f"AUC {_with_mark(f'{row.auc:.2f} ± {row.auc_ci:.2f}', row.auc_mark)}"]
    parts += [f"{m} to 0.5 / 0.9: {_time(row, m, 0.5)} / {_time(row, m, 0.9)}" for m in learned]
    if row.failed_epochs:
        parts.append(_seeds(row).split(" + ", 1)[1])
    elif row.seeds != seeds:
        parts.append(f"{row.seeds} seeds")
    return parts


def headlines(rows: list[Row]) -> list[Headline]:
    """One matrix per protocol name, for its latest version only (older versions stay in the
    full table); a version's budget is fixed, but a store holding a draft run under another
    budget gets one matrix per budget rather than a mix."""
    latest: dict[str, int] = {}
    for r in rows:
        latest[r.protocol] = max(latest.get(r.protocol, r.version), r.version)
    out = []
    for protocol, version in latest.items():
        latest_rows = [r for r in rows if (r.protocol, r.version) == (protocol, version)]
        budgets = list(dict.fromkeys(r.budget for r in latest_rows))
        for budget in budgets:  # one budget per version, unless a store mixes drafts
            mine = [r for r in latest_rows if r.budget == budget]
            title = f"{protocol} v{version}" + (f", budget {budget}" if len(budgets) > 1 else "")
            out.append(_headline(title, mine))
    return out


def _headline(title: str, rows: list[Row]) -> Headline:
    """The task x agent matrix of rows that share one protocol version and budget."""
    agents = list(dict.fromkeys(r.agent for r in rows))
    matrix = []
    for task, backend in dict.fromkeys((r.task, r.backend) for r in rows):
        by_agent = {r.agent: r for r in rows if (r.task, r.backend) == (task, backend)}
        learned = _learned(list(by_agent.values()))
        first = max(by_agent.values(), key=lambda r: r.seeds)  # not an all-failed row
        label = task + ("" if learned else " (no module reached 0.5)")
        matrix.append((f"{label}, physics {backend}, {first.seeds} seeds, "
                       f"{first.env_steps} env steps/seed",
                       [_headline_cell(by_agent.get(a), learned, first.seeds)
                        for a in agents]))
    return Headline(title, agents, matrix)


def headline_markdown(headline: Headline, baseline: str = DEFAULT_BASELINE) -> list[str]:
    """The matrix with an agent per row and a task per column: a protocol has few tasks and
    more agents, so the table stays narrow enough for a phone."""
    lines = [f"## {headline.title}", ""] + markdown_table(
        ["agent", *(task for task, _ in headline.rows)],
        ([agent, *("<br>".join(cells[i]) for _, cells in headline.rows)]
         for i, agent in enumerate(headline.agents)))
    return lines + ["", f"▲ / ▼: better / worse than `{baseline}` at alpha {stats.ALPHA} per "
                        f"tail; times are median env steps, `>N` censored "
                        f"([{READING.lower()}](#{_anchor(READING)})).", ""]


def _anchor(heading: str) -> str:
    """The id Markdown's toc extension gives a heading (lower case, spaces to hyphens)."""
    return heading.lower().replace(" ", "-")


def to_markdown(rows: list[Row], baseline: str,
                images: list[tuple[str, str]] = (), orders: list[str] = ()) -> str:
    """The page: the pre-registered primary measures, one headline table per protocol version,
    the developmental orders and module selection (`orders`, from `order_markdown` and
    `selection_markdown`), how to read them, every row,
    then the figures (`images`: (caption, path relative to the page))."""
    lines = [f"# {page_title(rows)}", "",
             f"One table per protocol version, its agents side by side; "
             f"[{READING.lower()}](#{_anchor(READING)}) is below them, every row after that.",
             ""] + primary_markdown(rows)
    for headline in headlines(rows):
        lines += headline_markdown(headline, baseline)
    lines += list(orders)
    lines += [f"## {READING}", "", *notes(baseline), ""]
    lines += ["## Every row (all protocol versions and budgets)", ""]
    lines += compact_table(COLUMNS, (_cells(r) for r in rows), SHORT_COLUMNS, "leaderboard.csv")
    if images:
        lines += ["", "## Figures", ""]
        for caption, path in images:
            lines += [f"![{caption}]({path})", "", caption, ""]
    return "\n".join(lines).rstrip() + "\n"


def page_title(rows: list[Row]) -> str:
    """'allocation v2 leaderboard' for one protocol version's rows, else the generic title."""
    versions = sorted({(r.protocol, r.version) for r in rows})
    if len(versions) == 1:
        return f"{versions[0][0]} v{versions[0][1]} leaderboard"
    names = sorted({p for p, _ in versions})
    return f"{', '.join(names)} leaderboard" if len(names) <= 3 else "curious_bench leaderboard"


def headline_snippet(rows: list[Row], baseline: str) -> str:
    """The pre-registered measures and the headline tables alone (`headline.md`), for pages
    that embed the result (the docs home page)."""
    lines = [line for line in primary_markdown(rows)
             if not line.startswith("## ") and not line.startswith("Declared with")]
    for headline in headlines(rows):
        lines += headline_markdown(headline, baseline)[2:]
    text = "\n".join(lines).replace(f" ([{READING.lower()}](#{_anchor(READING)}))", "")
    return text.strip() + "\n"


def to_csv(rows: list[Row]) -> str:
    """Machine-readable: one column per number (CIs and marks separate)."""
    modules = sorted({m for r in rows for m in r.modules})
    header = (["protocol", "protocol_version", "budget", "task", "backend", "agent", "seeds",
                     "final", "final_ci95_t", "final_iqm",
                     "final_iqm_lo", "final_iqm_hi", "final_mark", "final_p_better",
                     "final_p_worse", "auc", "auc_ci95_t", "auc_mark", "auc_p_better",
                     "auc_p_worse", *[f"final_{m}" for m in modules],
                     *[f"t{round(100 * h)}_{m}{part}" for m in modules
                       for h in stats.COMPETENCE_THRESHOLDS
                       for part in ("", "_censored", "_mark", "_p_earlier", "_p_later")],
                     "env_steps", "cells_wall_time_s", "device", "failed_seeds",
                     "failed_epochs", "primary_measure", "primary_median",
                     "primary_censored", "primary_p_earlier", "primary_p_later",
                     "primary_complete"])

    def line(r: Row) -> list:
        times = [v for m in modules for h in stats.COMPETENCE_THRESHOLDS
                 for v in (*r.times.get((m, h), ("", "", "")),
                           *r.time_p.get((m, h), (math.nan, math.nan)))]
        return [r.protocol, r.version, r.budget, r.task, r.backend, r.agent, r.seeds, r.final,
                r.final_ci, r.final_iqm, *r.final_iqm_ci, r.final_mark, *r.final_p, r.auc, r.auc_ci,
                r.auc_mark, *r.auc_p,
                *[r.modules.get(m, "") for m in modules], *times, r.env_steps, r.wall_time,
                r.device, len(r.failed_epochs), " ".join(map(str, r.failed_epochs)),
                r.primary, *(r.primary_time if r.primary else ("", "")), *r.primary_p,
                r.primary_complete if np.isfinite(r.primary_p[0]) else ""]

    return csv_text(header, map(line, rows))


def records_csv(trials: list[Trial]) -> str:
    """Every stored epoch of every trial: the records behind the tables."""
    per_module = ("eval_success", "competence", "lp", "selector_probs")
    header = ["protocol", "protocol_version", "task", "agent", "seed", "trial_id", "epoch",
              "env_steps", "wall_time_s", "eval_success_mean", *per_module]

    def lines(t: Trial):
        e, m = t.epochs, t.meta
        for i in range(e["epoch"].shape[0]):
            per = [" ".join(f"{v:.4g}" for v in e[k][i]) if k in e else "" for k in per_module]
            yield [m["protocol"], m["protocol_version"], m["task"], m["agent"], m["seed"],
                   m["trial_id"], int(e["epoch"][i]), int(e["env_steps"][i]), e["wall_time"][i],
                   e["eval_success_mean"][i], *per]

    return csv_text(header, (row for t in trials for row in lines(t)))


def _html_table(header, rows) -> str:
    """Cells are strings, or lists of strings drawn one per line."""
    def cell(c):
        return "<br>".join(map(html.escape, c)) if isinstance(c, list) else html.escape(c)

    head = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(c)}</td>" for c in cells) + "</tr>"
                   for cells in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def to_html(rows: list[Row], baseline: str, images: list[tuple[str, str]]) -> str:
    tops = "".join(f"<h2>{html.escape(h.title)}</h2>"
                   + _html_table(["task", *h.agents], [[t, *c] for t, c in h.rows])
                   for h in headlines(rows))
    # The notes' Markdown emphasis and code marks dropped: plain text in the HTML page.
    reading = "".join(f"<li>{html.escape(n[2:].replace('**', '').replace('`', ''))}</li>"
                      for n in notes(baseline))
    figs = "".join(f'<figure><img src="{html.escape(src)}" alt="{html.escape(cap)}">'
                   f"<figcaption>{html.escape(cap)}</figcaption></figure>" for cap, src in images)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>curious_bench leaderboard"
            f"</title><style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:"
            f"collapse}}td,th{{border:1px solid #ccc;padding:4px 8px;font-size:90%}}"
            f"img{{max-width:100%}}td{{vertical-align:top}}</style></head><body>"
            f"<h1>curious_bench leaderboard</h1>{tops}<h2>{READING}</h2><ul>{reading}</ul>"
            f"<h2>Every row (all protocol versions and budgets)</h2>"
            f"{_html_table(COLUMNS, [_cells(r) for r in rows])}"
            f"<h2>Figures</h2>{figs}"
            f"</body></html>\n")


# -- the whole output directory ----------------------------------------------------------------
def _figures(groups: dict[Key, list[Trial]], out_dir: pathlib.Path) -> list[tuple[str, str]]:
    """One learning-curve figure per (protocol, version, budget, task), one per-module figure
    per agent there (its first seed)."""
    images = []
    by_task: dict[Key, dict[str, list[Trial]]] = defaultdict(dict)
    for key, members in groups.items():
        by_task[key._replace(agent="")][key.agent] = members
    for where, agents in sorted(by_task.items()):
        run_name = f"{where.protocol}-v{where.version}-{where.budget}"
        label = _where(where)
        # MJX keeps the names its figures had before the C backend existed
        task = where.task + ("" if where.backend in ("mjx", "jax") else f"-{where.backend}")
        name = f"figures/{run_name}_{task}_curves.png"
        figures.learning_curves(agents, label, out_dir / name)
        images.append((f"{label}: learning curves", name))
        if _developing(agents):
            name = f"figures/{run_name}_{task}_development.png"
            figures.developmental(dict(sorted(agents.items())), label, out_dir / name)
            images.append((f"{label}: per module, mean over seeds", name))
        spot = fault.fault_of(next(iter(agents.values()))[0])
        if spot is not None:
            name = f"figures/{run_name}_{task}_fault.png"
            figures.around_fault(dict(sorted(agents.items())), spot.module, spot.env_steps,
                                 label, out_dir / name)
            images.append((f"{label}: around the fault on {spot.module}", name))
        for agent, seeds in sorted(agents.items()):
            run = seeds[0]
            name = f"figures/{run_name}_{task}_{agent}_seed{run.meta['seed']}_modules.png"
            figures.module_curves(run, f"{label}, {agent}, seed {run.meta['seed']}",
                                  out_dir / name)
            images.append((f"{label}, {agent}, seed {run.meta['seed']}: per module", name))
    return images


def _where(where: Key) -> str:
    """'task (protocol vN, budget B, physics P)': a task's trials of one protocol version."""
    return (f"{where.task} ({where.protocol} v{where.version}, budget {where.budget}, "
            f"physics {where.backend})")


def _developing(agents: dict[str, list[Trial]]) -> bool:
    """A task with two or more achievable modules has a developmental order to show."""
    first = next(iter(agents.values()))[0]
    return int(first.achievable.sum()) >= 2


def _latest_tasks(groups: dict[Key, list[Trial]]) -> list[tuple[Key, dict[str, list[Trial]]]]:
    """(protocol, version, budget, task) with its agents' trials, for each protocol's latest
    version only (as the headlines: older versions stay in the full table)."""
    by_task: dict[Key, dict[str, list[Trial]]] = defaultdict(dict)
    latest: dict[str, int] = {}
    for key, members in groups.items():
        by_task[key._replace(agent="")][key.agent] = members
        latest[key.protocol] = max(latest.get(key.protocol, key.version), key.version)
    return [(where, agents) for where, agents in sorted(by_task.items())
            if where.version == latest[where.protocol]]


def order_markdown(groups: dict[Key, list[Trial]]) -> list[str]:
    """Per task with several achievable modules and per agent, for each protocol's latest
    version: in how many seeds the modules first reached 0.5 and 0.9 in each order (SPEC
    finding 1: the developmental order)."""
    lines = []
    for where, agents in _latest_tasks(groups):
        if not _developing(agents):
            continue
        lines += [f"### {_where(where)}", ""]
        header = ["agent", *(f"order to {h}" for h in stats.COMPETENCE_THRESHOLDS)]
        cells = []
        for agent, trials in sorted(agents.items()):
            cells.append([agent, *("<br>".join(
                f"{order} ({n})" for order, n in Counter(
                    stats.passing_order(t, h) for t in trials).most_common())
                for h in stats.COMPETENCE_THRESHOLDS)])
        lines += markdown_table(header, cells) + [""]
    if lines:
        lines = ["## Developmental order", "",
                 "The order in which the achievable modules' eval success first reached each "
                 "level, and in how many seeds (`<` earlier, `=` the same epoch; a module that "
                 "never did is left out, `none`: none did).", "", *lines]
    return lines


def selection_markdown(groups: dict[Key, list[Trial]]) -> list[str]:
    """Per task with several modules and per agent, for each protocol's latest version: where
    its rollouts went, each achievable module's selection probability (the distractors'
    summed), mean over seeds, averaged over the run and at the last epoch."""
    lines = []
    for where, agents in _latest_tasks(groups):
        first = next(iter(agents.values()))[0]
        if len(first.module_names) < 2 or any(
                "selector_probs" not in t.epochs for ts in agents.values() for t in ts):
            continue
        achievable = np.flatnonzero(first.achievable)
        others = np.flatnonzero(~np.asarray(first.achievable, bool))
        header = ["agent", *(first.module_names[m] for m in achievable)]
        header += [f"distractors ({len(others)}, summed)"] if len(others) else []
        cells = []
        for agent, trials in sorted(agents.items()):
            # Per seed (a seed stopped at its budget's stop_at has fewer epochs): (run, last).
            per_seed = np.array([[(p.mean(0), p[-1]) for p in _selection(t, achievable, others)]
                                 for t in trials])  # seeds, columns, (run, last)
            cells.append([agent, *(f"{run:.2f} / {last:.2f}"
                                   for run, last in np.nanmean(per_seed, axis=0))])
        lines += [f"### {_where(where)}", "", *markdown_table(header, cells), ""]
    if lines:
        lines = ["## Module selection", "",
                 "Where each agent's practice went: the probability with which each module "
                 "was drawn for a rollout (and, for the modular agents, for its share of the "
                 "minibatch), mean over seeds, averaged over the run / at the last epoch "
                 "(uniform: 1 / the number of modules). `her-flat`'s policy always sees every "
                 "module's goal; its draw only picks the module its evaluation scores.", "",
                 *lines]
    return lines


def _faulted_tasks(groups: dict[Key, list[Trial]]):
    """(protocol, version, budget, task) of each protocol's latest version whose trials ran
    with a sensory fault, with the fault and its agents' trials."""
    for where, agents in _latest_tasks(groups):
        first = fault.fault_of(next(iter(agents.values()))[0])
        if first is not None:
            yield where, first, agents


def fault_markdown(groups: dict[Key, list[Trial]], baseline: str) -> list[str]:
    """Per faulted task: each agent's medians over seeds of the faulted module's records
    around the fault, then each agent's one-tailed tests against `baseline`."""
    lines = []
    for where, spot, agents in _faulted_tasks(groups):
        summaries = {a: fault.summarize(a, ts, spot) for a, ts in sorted(agents.items())}
        header = ["agent", "seeds", "at 0.9 before", "success before / after", "t50 after",
                  "t90 after", "mean success after", "selection before / after",
                  "selection doubled after", "LP at / max after"]
        cells = []
        for agent, s in summaries.items():
            m = s.measures
            med = {k: float(np.nanmedian(v)) if np.isfinite(v).any() else math.nan
                   for k, v in m.items()}
            doubled = m.get("doubled", np.array([np.nan]))
            reachable = np.isfinite(doubled)
            cells.append([
                agent, str(s.seeds), f"{int((m['before'] >= 0.9).sum())}/{s.seeds}",
                f"{med['before']:.2f} / {med['after']:.2f}",
                *(stats.format_time(*stats.median_time(*s.recovery[h]))
                  for h in stats.COMPETENCE_THRESHOLDS),
                f"{med['mean_after']:.2f}",
                (f"{med['share_before']:.2f} / {med['share_after']:.2f}"
                 if "share_after" in med else "not recorded"),
                (stats.format_time(*stats.median_time(doubled[reachable],
                                                      m["doubled_censored"][reachable] > 0))
                 + (f" ({int(reachable.sum())} seeds)" if reachable.sum() < s.seeds else "")
                 if reachable.any() else "unattainable (twice its share exceeds 1)"
                 if "doubled" in m else "not recorded"),
                (f"{med['lp_at']:.3f} / {med['lp_max_after']:.3f}" if "lp_at" in med
                 else "not recorded")])
        lines += [f"### {_where(where)}", "",
                  f"Fault on `{spot.module}`'s sensor after epoch {spot.epoch} "
                  f"({spot.env_steps:,.0f} env steps per seed). Medians over seeds; times in "
                  "env steps from the fault (`>`: censored at the budget).", "",
                  *markdown_table(header, cells), ""]
        if baseline in summaries:
            for agent, s in summaries.items():
                if agent == baseline:
                    continue
                ps = fault.comparisons(s, summaries[baseline])
                lines.append(f"- `{agent}` against `{baseline}`, one-tailed exact Mann-Whitney "
                             "p that it does better: " + "; ".join(
                                 f"{name} {p:.2g}" for name, p in ps.items()
                                 if np.isfinite(p)) + ".")
            lines.append("")
    if lines:
        lines = ["## Around the fault", "",
                 "The faulted module's eval success through the faulty sensor, the share of "
                 f"rollouts selection gave it (mean of the {fault.WINDOW} epochs before / "
                 f"after the fault) and its learning progress (SPEC finding 5). Uncorrected, "
                 "except where the protocol pre-registered a primary measure (above).", "",
                 *lines]
    return lines


def _selection(trial: Trial, achievable: np.ndarray, others: np.ndarray) -> list[np.ndarray]:
    """Per epoch: each achievable module's selection probability, then the distractors' sum."""
    probs = trial.epochs["selector_probs"]
    return [probs[:, m] for m in achievable] + ([probs[:, others].sum(1)] if len(others) else [])


def write(store_path: str | pathlib.Path, out_dir: str | pathlib.Path = DEFAULT_OUT,
          protocol: str | None = None, baseline: str = DEFAULT_BASELINE,
          with_figures: bool = True,
          seeds: tuple[int, ...] | None = None) -> dict[str, pathlib.Path]:
    """Write leaderboard.md/.csv/.html, records.csv and figures/ into `out_dir`, from the
    trials of `protocol` (default: all) and of `seeds` (default: all)."""
    out_dir = pathlib.Path(out_dir)
    check_writable(out_dir)
    with Store(store_path, create=False) as store:
        trials, failed = store.trials(protocol), store.trials(protocol, status="failed")
    if seeds is not None:
        wanted = set(seeds)
        trials, failed = ([t for t in ts if int(t.meta["seed"]) in wanted]
                          for ts in (trials, failed))
    if not trials and not failed:
        raise UserError(f"no finished trials in {store_path}"
                         + (f" for protocol {protocol!r}" if protocol else "")
                         + (f" with seeds {sorted(seeds)}" if seeds is not None else ""))
    rows = build_rows(trials, baseline, failed)  # refuses repeated seeds before writing
    groups = group(trials)
    images = _figures(groups, out_dir) if with_figures else []
    paths = {"md": out_dir / "leaderboard.md", "headline": out_dir / "headline.md",
             "csv": out_dir / "leaderboard.csv",
             "html": out_dir / "leaderboard.html", "records": out_dir / "records.csv"}
    paths["md"].write_text(to_markdown(rows, baseline, images,
                                       order_markdown(groups) + selection_markdown(groups)
                                       + fault_markdown(groups, baseline)))
    paths["headline"].write_text(headline_snippet(rows, baseline))
    paths["csv"].write_text(to_csv(rows))
    paths["html"].write_text(to_html(rows, baseline, images))
    paths["records"].write_text(records_csv(trials))
    return paths
