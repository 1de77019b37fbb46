"""The scaling study: results and cost against the number of modules (SPEC §3).

Two series of registered tasks, each point one task id:
  distractors  a base task plus d distractor modules: ModularFetch-4M{d}D-v2 (the paper's 4
               modules, 4 + d up to 16) in `full`; ModularFetch-1A{d}D-v2 (Reach, the module a
               CPU budget learns, 1 + d up to 16) in `reduced`
  achievable   ModularFetch-{n}A-v2: n achievable modules from 1-3 cubes (up to 13)

Studies (protocols with series, `protocol.scaling_study`; stored under protocol `scaling-<name>`):
  smoke    the pure-JAX stand-in (PointPush-Standin-1A/2A-v1, PointPush-Standin-v1 = 2A + 1
           distractor) with 1-3 modules and the smoke budget: exercises the pipeline in tests and
           CI, says nothing about the Fetch tasks
  reduced  the default, sized for a small CPU: Reach + 0, 7, 15 distractors and 1, 4, 10
           achievable modules, 5 seeds, the `scaling-reduced` budget (quick's); curious and
           muvfa-random only (inverse-competence's ranking among 15 distractors is on the
           quick protocol's 1A15D row)
  full     both series to their ends (16 and 13 modules), 10 seeds, the paper's budget

`run(study, store, work_dir, executor)` runs the cells not yet finished (any executor: local or
Ray); `tables(study, store)` and `write_outputs` turn the store's records into the results table
(final achievable success and AUC per agent, 95 % CIs over seeds, one-tailed Mann-Whitney marks
against the baseline agent at alpha 0.01), the cost table (training env steps/s, compile time,
peak memory) and their figures.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np

from curious_bench import results, stats
from curious_bench.baselines import agents as agent_registry
from curious_bench.core.registry import lookup
from curious_bench.protocol import (
    Protocol,
    backend_of,
    budget_digest,
    get_protocol,
    list_protocols,
    tier_summary,
)
from curious_bench.store import DEFAULT_WORK_DIR, Store, Trial
from curious_bench.tables import compact_table, csv_text, markdown_table


def _studies() -> dict[str, Protocol]:
    protocols = (get_protocol(n) for n in list_protocols())
    return {p.study: p for p in protocols if p.points}


def list_studies() -> list[str]:
    return list(_studies())


def get_study(name: str) -> Protocol:
    """The scaling study `name` (`reduced`: the protocol `scaling-reduced`)."""
    return lookup("scaling study", name, _studies())


def with_agents(study: Protocol, agents: tuple[str, ...]) -> Protocol:
    """The study with more agents beside its own (a plug-in, another shipped agent): their cells
    run and their rows join the tables, marked against the study's baseline; the study's own
    trials and its pre-registered test are unchanged. An unknown name is a one-line error."""
    for name in agents:
        agent_registry.get(name)
    return dataclasses.replace(study, agents=tuple(dict.fromkeys(study.agents + tuple(agents))))


def run(study: Protocol, store: Store, work_dir: str, executor=None, **kwargs):
    """Run the study's unfinished cells (`runner.run_cells`: skip finished, store as they come)."""
    from curious_bench.runner import run_cells

    kwargs.setdefault("chunk_epochs", study.chunk_epochs)
    return run_cells(study.cells(), store, work_dir, executor, **kwargs)


# -- aggregation: the store's trials -> table rows (pure) ---------------------------------------
# The statistics are the leaderboard's (`results.build_rows`: one group per protocol
# version, budget, task and agent, a repeated seed refused, the same tests and p columns); a
# scaling row is a leaderboard row placed on its series point.
def study_trials(study: Protocol, trials: list[Trial]) -> list[Trial]:
    """The trials of this study's cells: its version, budget, seeds, tasks, agents and physics
    backend (a run of it with `--backend` on another is not the study)."""
    wanted = {(c.task_id, c.agent_name, c.backend) for c in study.cells()}  # None: MJX

    def cell(t: Trial, config: dict):
        backend = backend_of(config)
        return t.meta["task"], t.meta["agent"], None if backend in ("mjx", "jax") else backend

    budget = budget_digest(study.train)
    out = []
    for t in trials:
        config = json.loads(t.meta["config_json"])
        if (cell(t, config) in wanted and int(t.meta["seed"]) in study.seeds
                and int(t.meta["protocol_version"]) == study.version
                and budget_digest(config["train"]) == budget):
            out.append(t)
    return out


def group_trials(study: Protocol, trials: list[Trial]) -> dict[tuple[str, str], list[Trial]]:
    """(task, agent) -> its trials, for this study's cells only."""
    groups: dict[tuple[str, str], list[Trial]] = {}
    for t in study_trials(study, trials):
        groups.setdefault((t.meta["task"], t.meta["agent"]), []).append(t)
    return groups


def _mark(mark: str) -> str:
    return "" if mark == "baseline" else mark  # the tables leave the baseline's cells blank


def _scaling_row(point, row: results.Row, module: str) -> dict:
    out = dict(series=point.series, n_modules=point.n_modules, task=point.task_id,
               agent=row.agent, seeds=row.seeds, failed=len(row.failed_epochs),
               final=row.final, final_ci=row.final_ci, final_mark=_mark(row.final_mark),
               final_p_better=row.final_p[0], final_p_worse=row.final_p[1], auc=row.auc,
               auc_ci=row.auc_ci, auc_mark=_mark(row.auc_mark), auc_p_better=row.auc_p[0],
               auc_p_worse=row.auc_p[1])
    nan = float("nan")
    for h in stats.COMPETENCE_THRESHOLDS:
        median, censored, mark = row.times.get((module, h), (nan, False, ""))
        if row.seeds == 0:
            mark = results.FAILED
        q25, q75 = row.time_quartiles.get((module, h), (nan, nan))
        early, late = row.time_p.get((module, h), (nan, nan))
        name = f"t{round(100 * h)}"
        out.update({name: median, f"{name}_censored": censored, f"{name}_q25": q25,
                    f"{name}_q75": q75, f"{name}_mark": _mark(mark),
                    f"{name}_p_earlier": early, f"{name}_p_later": late})
    return out


def result_rows(study: Protocol, trials: list[Trial], failed: list[Trial] = ()) -> list[dict]:
    """One row per (series point, agent): final success and AUC with 95 % CIs, the study's
    module's times to 0.5 and 0.9 (median and quartiles over seeds), marks and p against the
    baseline, over the finished seeds; `failed` counts the seeds whose training diverged."""
    rows = results.build_rows(study_trials(study, trials), study.baseline,
                                  study_trials(study, list(failed)))
    by_cell = {(r.task, r.agent): r for r in rows}
    return [_scaling_row(p, by_cell[p.task_id, agent], study.competence_module)
            for p in study.points for agent in study.agents if (p.task_id, agent) in by_cell]


def growth_exponents(study: Protocol, trials: list[Trial], threshold: float = 0.9,
                     n_resamples: int = 10_000, seed: int = 0) -> list[dict]:
    """Per series and agent: the least-squares slope of log(median time to `threshold`) on
    log N over the series' points (time grows as N^slope), with a 95 % percentile-bootstrap CI
    (seeds resampled with replacement within each point, `scipy.stats.bootstrap`). A censored
    seed counts at its budget, so where a median is censored the slope is a bound (`censored`)."""
    from scipy.stats import bootstrap

    groups, out = group_trials(study, trials), []
    module = study.competence_module
    for series in dict.fromkeys(p.series for p in study.points):
        points = [p for p in study.points if p.series == series]
        for agent in study.agents:
            cells = [(p.n_modules, groups.get((p.task_id, agent))) for p in points]
            cells = [(n, ts) for n, ts in cells if ts]
            if len(cells) < 2:
                continue
            times = [stats.seeds_time_to_competence(ts, module, threshold) for _, ts in cells]
            log_n = np.log([n for n, _ in cells])

            def slope(*samples, axis=-1):
                medians = np.log(np.stack([np.median(x, axis=axis) for x in samples], -1))
                centred = log_n - log_n.mean()
                return ((medians - medians.mean(-1, keepdims=True)) @ centred
                        / (centred @ centred))

            samples = [c.steps for c in times]
            if min(map(len, samples)) < 2:  # one seed at a point (the rest diverged): no CI
                low = high = math.nan
            else:
                ci = bootstrap(samples, slope, n_resamples=n_resamples, method="percentile",
                               random_state=seed).confidence_interval
                low, high = ci.low, ci.high
            out.append(dict(series=series, agent=agent, points=len(cells),
                            exponent=float(slope(*samples)), lo=float(low), hi=float(high),
                            censored=any(stats.median_time(*c)[1] for c in times)))
    return out


def growth_markdown(study: Protocol, rows: list[dict], threshold: float = 0.9) -> str:
    header = ["series", "agent", "points", f"exponent of {study.competence_module}'s time to "
              f"{threshold} in N", "95 % bootstrap CI"]
    body = "\n".join(markdown_table(header, (
        [r["series"], r["agent"], r["points"],
         f"{r['exponent']:.2f}" + (" (a bound: a censored median)" if r["censored"] else ""),
         f"[{r['lo']:.2f}, {r['hi']:.2f}]" if np.isfinite(r["lo"])
         else "none (a point with one seed)"] for r in rows))) + "\n"
    return body + ("\nTime to competence grows as N^exponent: the least-squares slope of "
                   "log(median time) on log N over the series' points; CI from 10 000 "
                   "bootstrap resamples of the seeds within each point.\n")


def primary_tests(study: Protocol, trials: list[Trial]) -> list[dict]:
    """The study's pre-registered primary test (`study.primary`) at each point: the measure's
    median over seeds for its agent and its baseline, and the one-tailed exact Mann-Whitney p
    that the agent is earlier (`stats.time_pvalues`). Tested at every point with more than one
    module (with one there is nothing to select: reported, not tested), Bonferroni over those
    points: significant at p < alpha / their number. `complete`: both agents have all the
    study's seeds there (the look is the table once every point is)."""
    measure = study.primary
    if measure is None:
        return []
    points = list({p.task_id: p for p in reversed(study.points)}.values())[::-1]  # one per task
    tested = [p for p in points if p.n_modules > 1]
    alpha = measure.alpha / len(tested)
    groups, out = group_trials(study, trials), []
    for p in points:
        mine, base = groups.get((p.task_id, measure.agent)), groups.get((p.task_id,
                                                                          measure.baseline))
        if not mine or not base:
            continue
        times = [stats.seeds_time_to_competence(ts, measure.modules, measure.threshold)
                 for ts in (mine, base)]
        (median, censored), (base_median, base_censored) = (stats.median_time(*c)
                                                            for c in times)
        p_earlier = stats.time_pvalues(*times[0], *times[1])[0] if p in tested else math.nan
        out.append(dict(n_modules=p.n_modules, task=p.task_id, agent=measure.agent,
                        seeds=len(mine), median=median, censored=censored,
                        baseline=measure.baseline, baseline_seeds=len(base),
                        baseline_median=base_median, baseline_censored=base_censored,
                        tested=p in tested, p_earlier=p_earlier, alpha=alpha,
                        significant=bool(p in tested and p_earlier < alpha),
                        complete=len(mine) == len(base) == len(study.seeds)))
    return out


def primary_markdown(study: Protocol, rows: list[dict]) -> str:
    """The primary test's table and what it was declared as; says so when it is not yet the
    look (a point without all its seeds, or a point not run)."""
    measure = study.primary
    if measure is None:
        return ""
    points = {p.task_id: p for p in study.points}.values()
    k = sum(p.n_modules > 1 for p in points)
    done = sum(r["complete"] for r in rows)
    header = ["modules", "task", f"`{measure.agent}`", f"`{measure.baseline}`",
              f"p (`{measure.agent}` earlier)", f"significant at p < {measure.alpha / k:.2g}"]
    body = "\n".join(markdown_table(header, (
        [r["n_modules"], f"`{r['task']}`",
         f"{stats.format_time(r['median'], r['censored'])} ({r['seeds']} seeds)",
         f"{stats.format_time(r['baseline_median'], r['baseline_censored'])} "
         f"({r['baseline_seeds']} seeds)",
         f"{r['p_earlier']:.2g}" if r["tested"] else "not tested",
         ("yes" if r["significant"] else "no") if r["tested"] else ""] for r in rows))) + "\n"
    status = ("" if done == len(points) else
              f"\n\n**Not the pre-registered look:** {done} of {len(points)} points have every "
              f"seed of both agents; the test is read once, when all have.")
    return (f"Declared with the study before its first cell ran (`curious_bench/protocol.py`, "
            f"`notes/`): per seed, **{measure.name}** in env steps (censored at the budget), "
            f"median over seeds in the table; `{measure.agent}` earlier than "
            f"`{measure.baseline}` by the one-tailed exact Mann-Whitney U test (a censored time "
            f"later than every observed one) at each point with more than one module, alpha "
            f"{measure.alpha} Bonferroni-corrected over those {k} points. With one module both "
            f"agents have nothing to select: reported, not tested.{status}\n\n{body}")


def steps_per_second(trials: list[Trial]) -> float:
    """Training env steps/s of a cell (its seeds run in one program): the steps after its first
    chunk over the wall time after it, so neither compilation nor an interrupted earlier call
    counts. Every epoch of a chunk records the chunk's end time (`runner.run_cell`), so the
    steps are counted from the first chunk's last epoch (the last one with the first wall
    time). A one-chunk cell falls back to its steps over wall minus compile time."""
    epochs, meta, n_seeds = trials[0].epochs, trials[0].meta, len(trials)
    steps = np.asarray(epochs.get("env_steps", ()), float)
    wall = np.asarray(epochs.get("wall_time", ()), float)
    if wall.size >= 2 and wall[-1] > wall[0]:
        i0 = int(np.flatnonzero(wall == wall[0])[-1])  # the first chunk's last epoch
        return float((steps[-1] - steps[i0]) * n_seeds / (wall[-1] - wall[0]))
    run_time = meta["wall_time"] - meta["compile_time"]
    return float(meta["env_steps"] * n_seeds / run_time) if run_time > 0 else float("nan")


def cost_rows(study: Protocol, trials: list[Trial]) -> list[dict]:
    """One row per (series point, agent): what its trials cost, summed over the cells that ran
    them (usually one: a cell's seeds share one program; more where they were run in parts)."""
    groups, rows = group_trials(study, trials), []
    sample_updates = tier_summary(study.train, 1)["sample_updates"]  # per seed, any task
    for p in study.points:
        for agent in study.agents:
            point = groups.get((p.task_id, agent))
            if not point:
                continue
            cells: dict[str, list[Trial]] = {}
            for t in point:
                cells.setdefault(t.meta["cell_id"], []).append(t)
            # wall/compile time, steps and memory are each cell's, in its first trial's meta
            metas = [c[0].meta for c in cells.values()]
            steps = [int(m["env_steps"] or 0) * len(c) for m, c in zip(metas, cells.values())]
            seconds = sum(s / steps_per_second(c) for s, c in zip(steps, cells.values()))
            memory = [m["peak_memory"] for m in metas if m["peak_memory"] is not None]
            rows.append(dict(series=p.series, n_modules=p.n_modules, task=p.task_id, agent=agent,
                             seeds=len(point), env_steps=int(metas[0]["env_steps"] or 0),
                             sample_updates=sample_updates,
                             env_steps_per_s=sum(steps) / seconds if seconds else float("nan"),
                             compile_s=float(sum(m["compile_time"] for m in metas)),
                             wall_s=float(sum(m["wall_time"] for m in metas)),
                             peak_memory_mib=max(memory) / 2**20 if memory else float("nan"),
                             device=results.devices(point)))
    return rows


def tables(study: Protocol, store: Store) -> tuple[list[dict], list[dict]]:
    """(result rows, cost rows) from the store's trials of the study's protocol (finished;
    failed ones are counted in the result rows)."""
    trials = store.trials(study.name)
    failed = store.trials(study.name, status="failed")
    return result_rows(study, trials, failed), cost_rows(study, trials)


# -- outputs: Markdown + CSV tables, figures ----------------------------------------------------
RESULT_COLUMNS = ("series", "n_modules", "task", "agent", "seeds", "failed", "final", "final_ci",
                  "final_mark", "final_p_better", "final_p_worse", "auc", "auc_ci", "auc_mark",
                  "auc_p_better", "auc_p_worse",
                  *(f"t{h}{part}" for h in (50, 90)
                    for part in ("", "_censored", "_q25", "_q75", "_mark", "_p_earlier",
                                 "_p_later")))
PRIMARY_COLUMNS = ("n_modules", "task", "agent", "seeds", "median", "censored", "baseline",
                   "baseline_seeds", "baseline_median", "baseline_censored", "tested",
                   "p_earlier", "alpha", "significant", "complete")
GROWTH_COLUMNS = ("series", "agent", "points", "exponent", "lo", "hi", "censored")
COST_COLUMNS = ("series", "n_modules", "task", "agent", "seeds", "env_steps", "sample_updates",
                "env_steps_per_s", "compile_s", "wall_s", "peak_memory_mib", "device")


def to_csv(rows: list[dict], columns: tuple[str, ...]) -> str:
    # Raw values, as the leaderboard's CSV: the csv writer keeps floats at full precision (a p
    # rounded from 0.0036 to 0.004, or alpha from 0.0025 to 0.003, would misstate the test).
    return csv_text(columns, ([r[k] for k in columns] for r in rows))


def _seeds(row: dict) -> str:
    """'5', or '4 + 1 failed' (seeds whose training diverged)."""
    return f"{row['seeds']}" + (f" + {row['failed']} failed" if row["failed"] else "")


def results_markdown(study: Protocol, rows: list[dict]) -> str:
    """Final and AUC success as mean ± 95 % CI over seeds, with Mann-Whitney marks."""
    module = study.competence_module
    header = ["series", "modules", "task", "agent", "seeds", "final success", "AUC",
              f"{module}: env steps to 0.5", f"{module}: env steps to 0.9"]

    def cells(r: dict) -> list[str]:
        head = [r["series"], r["n_modules"], f"`{r['task']}`", r["agent"], _seeds(r)]
        if r["seeds"] == 0:
            return head + ["failed: every seed diverged", "", "", ""]
        return head + [f"{r['final']:.3f} ± {r['final_ci']:.3f} {r['final_mark']}",
                       f"{r['auc']:.3f} ± {r['auc_ci']:.3f} {r['auc_mark']}",
                       f"{stats.format_time(r['t50'], r['t50_censored'])} {r['t50_mark']}",
                       f"{stats.format_time(r['t90'], r['t90_censored'])} {r['t90_mark']}"]

    body = "\n".join(markdown_table(header, map(cells, rows))) + "\n"
    note = (f"\n± is the {stats.SEED_CI} (t(0.975, n - 1) standard errors). ▲ / ▼: better "
            f"/ worse than `{study.baseline}` on the same task, one-tailed Mann-Whitney U, each "
            f"direction at alpha {stats.ALPHA} (a two-sided test at {2 * stats.ALPHA:g}); "
            f"no mark: tested, no significant difference; {stats.NOT_TESTABLE}: "
            f"too few seeds for alpha = {stats.ALPHA} (even complete separation gives p >= "
            f"alpha); {stats.NO_BASELINE}: `{study.baseline}` has no finished trials on that task. "
            f"AUC: the time-average of the achievable success curve over env steps. Env steps "
            f"to 0.5 / 0.9: until `{module}`'s evaluation success first reached it, median over "
            f"seeds; `>N`: censored (half the seeds or more never got there in the N env steps "
            f"of the run); marked by the same test with lower as better, a censored time "
            f"counting as later than every observed one. `+ k failed`: k seeds whose training "
            f"diverged (stored as failed, not counted in the statistics; all failed: `failed`)."
            f"\n")
    return body + note


def cost_markdown(rows: list[dict]) -> str:
    header = ["series", "modules", "task", "agent", "seeds", "env steps per seed",
              "sample-updates per seed", "env steps/s", "compile s", "wall s",
              "peak memory so far MiB (process or device)", "device"]
    shown = ["series", "modules", "agent", "seeds", "env steps per seed", "env steps/s",
             "wall s", "peak memory so far MiB (process or device)", "device"]
    body = "\n".join(compact_table(header, (
        [r["series"], r["n_modules"], f"`{r['task']}`", r["agent"], r["seeds"], r["env_steps"],
         f"{r['sample_updates']:.3g}", f"{r['env_steps_per_s']:.0f}", f"{r['compile_s']:.1f}",
         f"{r['wall_s']:.1f}",
         f"{r['peak_memory_mib']:.0f}", r["device"]] for r in rows), shown, "cost.csv")) + "\n"
    note = ("\nenv steps/s: training env steps of all the cell's seeds (vmapped in one program) "
            "per second of wall time from the first to the last epoch (compilation excluded; "
            "learner updates, evaluation and checkpoints included). Compile s: this call's "
            "compilation (short when JAX's persistent cache had the program). Peak memory: the "
            "device's peak where it reports one, else the peak RSS of the process that ran the "
            "cell since it started, so a cell run after others in one process reports at least "
            "their peak.\n")
    return body + note


def write_outputs(study: Protocol, store: Store, out_dir: str | pathlib.Path,
                  command: str = "") -> list[pathlib.Path]:
    """results.{md,csv}, cost.{md,csv}, results.png and cost.png in `out_dir`."""
    from curious_bench import scaling_figures

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows, cost = tables(study, store)
    growth = growth_exponents(study, store.trials(study.name))
    primary = primary_tests(study, store.trials(study.name))
    title = f"Scaling study {study.study} v{study.version}"
    about = f"{study.description[0].upper()}{study.description[1:]}.\n\n"
    source = f"\nRegenerate: `{command}`\n" if command else ""
    tested = (f"## Pre-registered primary test\n\n{primary_markdown(study, primary)}\n"
              if study.primary else "")
    files = {
        "results.md": f"# {title}: results\n\n{about}"
                      f"![{study.competence_module}'s time to competence and success against "
                      f"the number of modules, per agent](results.png)\n\n{tested}"
                      f"## Every point\n\n"
                      f"{results_markdown(study, rows)}\n## Growth with N\n\n"
                      f"{growth_markdown(study, growth)}{source}",
        "growth.csv": to_csv(growth, GROWTH_COLUMNS),
        "results.csv": to_csv(rows, RESULT_COLUMNS),
        "cost.md": f"# {title}: cost\n\n{about}![wall time and memory against the number "
                   f"of modules](cost.png)\n\n{cost_markdown(cost)}{source}",
        "cost.csv": to_csv(cost, COST_COLUMNS),
        **({"primary.csv": to_csv(primary, PRIMARY_COLUMNS)} if study.primary else {}),
    }
    for name, text in files.items():
        (out / name).write_text(text)
    paths = [out / name for name in files]
    paths.append(scaling_figures.results_figure(study, rows, out / "results.png"))
    paths.append(scaling_figures.cost_figure(cost, out / "cost.png"))
    return paths


def output_dir(study: Protocol, out: str | None = None) -> pathlib.Path:
    """Where a study's tables and figures go: `out`, or leaderboard/scaling/<study>/."""
    return pathlib.Path(out or pathlib.Path("leaderboard") / "scaling" / study.study)


def main(study: str = "reduced", store: str | None = None, out: str | None = None,
         work_dir: str = DEFAULT_WORK_DIR, executor=None, command: str = "",
         agents: tuple[str, ...] = ()) -> list[pathlib.Path]:
    """Run a scaling study (skipping finished cells) on `executor` (default: this process),
    with `agents` beside its own, then write its tables and figures. Defaults: out =
    `output_dir`, store = <out>/records.sqlite."""
    spec = with_agents(get_study(study), agents)
    out_dir = output_dir(spec, out)
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        with Store(store or out_dir / "records.sqlite") as db:
            run(spec, db, work_dir, executor)
            return write_outputs(spec, db, out_dir, command)
    finally:
        getattr(executor, "close", lambda: None)()
