"""The scaling study's definitions and its tables, on synthetic store trials (no compile: the
run itself is exercised end to end, locally and on Ray, in tests/test_ray.py)."""

import dataclasses
import json

import numpy as np
import pytest

from curious_bench import protocol as proto
from curious_bench import results, scaling, scaling_figures, stats, tasks
from curious_bench.cli import main as cli_main
from curious_bench.core.errors import UserError
from curious_bench.store import Trial


@pytest.mark.parametrize("name", scaling.list_studies())
def test_every_point_has_the_number_of_modules_it_claims(name):
    study = scaling.get_study(name)
    for p in study.points:
        assert len(tasks.task_config(p.task_id).modules) == p.n_modules, p
    assert len(study.cells()) == len({p.task_id for p in study.points}) * len(study.agents)


def test_fetch_studies_reach_sixteen_and_ten_modules_and_full_goes_to_the_end():
    # Distractor series to 16 modules, achievable series to at least 10; 5 seeds can reach
    # alpha = 0.01 (3 vs 3 never can).
    for name, top in (("reduced", (16, 10)), ("full", (16, 13))):
        study = scaling.get_study(name)
        for series, most in zip((proto.DISTRACTORS, proto.ACHIEVABLE), top):
            counts = [p.n_modules for p in study.points if p.series == series]
            assert max(counts) == most and all(p.task_id.startswith("ModularFetch-")
                                               for p in study.points)
    assert {p.n_modules for p in scaling.get_study("full").points} == set(range(1, 17))
    reduced = scaling.get_study("reduced")
    assert len(reduced.seeds) >= 5
    assert all("reach" in tasks.task_config(p.task_id).module_names for p in reduced.points)


def fake_trial(study, task, agent, seed, curve, wall=10.0, compile_time=4.0, steps=1000):
    """A trial of one achievable module, `reach`, whose success curve is `curve`."""
    meta = dict(trial_id=f"{task}-{agent}-{seed}", cell_id=f"{task}-{agent}", task=task,
                agent=agent, seed=seed,
                protocol=study.name,
                protocol_version=study.version, wall_time=wall, compile_time=compile_time,
                env_steps=steps, peak_memory=2**20 * 64, device="1 x cpu:cpu",
                config_json=json.dumps({"train": proto.jsonable(study.train)}),
                module_names_json='["reach"]',
                achievable_json="[true]")
    curve = np.asarray(curve, float)
    epochs = np.arange(1.0, curve.size + 1)
    return Trial(meta, {"eval_success_mean": curve, "eval_success": curve[:, None], "epoch": epochs,
                        "env_steps": steps * epochs,
                        "wall_time": compile_time + (wall - compile_time) * epochs / curve.size})


def test_tables_give_means_cis_marks_and_cost():
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(6)))
    point = study.points[0]
    rng = np.random.default_rng(0)
    strong = [rng.uniform(0.7, 0.9, 3) for _ in study.seeds]
    weak = [rng.uniform(0.0, 0.2, 3) for _ in study.seeds]
    trials = ([fake_trial(study, point.task_id, "curious", s, c) for s, c in enumerate(strong)]
              + [fake_trial(study, point.task_id, proto.DEFAULT_BASELINE, s, c)
                 for s, c in enumerate(weak)]
              + [fake_trial(study, "PointPush-Standin-1A-v1", "curious", 99, [1.0])])  # not a seed
    rows = scaling.result_rows(study, trials)
    # The 2-module stand-in is a point of both series: the same cells appear in each.
    assert [(r["series"], r["agent"], r["n_modules"]) for r in rows] == [
        (series, agent, 2) for series in (proto.DISTRACTORS, proto.ACHIEVABLE)
        for agent in ("curious", proto.DEFAULT_BASELINE)]
    finals = np.asarray([c[-1] for c in strong])
    mean, half = stats.seed_ci(finals)
    assert rows[0]["final"] == pytest.approx(mean) and rows[0]["final_ci"] == pytest.approx(half)
    assert rows[0]["auc"] == pytest.approx(np.mean([stats.auc(c) for c in strong]))
    assert rows[0]["final_mark"] == rows[0]["auc_mark"] == "▲"  # 6 vs 6 seeds, all above
    assert rows[1]["final_mark"] == ""  # the baseline is not compared with itself
    cost = scaling.cost_rows(study, trials)
    # 3 epochs of 1000 steps per seed in (10 - 4) s after compiling: 2 epochs in 4 s, 6 seeds
    assert cost[0]["env_steps_per_s"] == pytest.approx(2 * 1000 * 6 / 4.0)
    assert cost[0]["peak_memory_mib"] == pytest.approx(64)
    assert cost[0]["wall_s"] == 10.0 and cost[0]["compile_s"] == 4.0
    # The same seeds run as two cells (3 + 3): the point costs both, at the same rate.
    for t in trials[:3]:
        t.meta["cell_id"] += "-first-half"
    (split, *_) = scaling.cost_rows(study, trials)
    assert split["wall_s"] == 20.0 and split["compile_s"] == 8.0 and split["seeds"] == 6
    assert split["env_steps_per_s"] == pytest.approx(2 * 1000 * 3 / 4.0)
    assert split["device"] == "1 x cpu:cpu"
    for t in trials[:3]:  # the first half on another machine: the row names both
        t.meta["device"] = "cpu B"
    (split, *_) = scaling.cost_rows(study, trials)
    assert split["device"] == "cpu B (3 seeds); 1 x cpu:cpu (3 seeds)"
    md = scaling.results_markdown(study, rows)
    assert "▲" in md and point.task_id in md
    assert scaling.to_csv(rows, scaling.RESULT_COLUMNS).count("\n") == 1 + len(rows)


def chunked_trial(study, seed, chunks, steps_per_epoch=1000, compile_time=4.0, chunk_s=2.0):
    """A trial whose epochs ran in chunks of the given lengths: every epoch of a chunk has the
    chunk's end time, as `runner.run_cell` records it."""
    trial = fake_trial(study, study.points[0].task_id, "curious", seed, np.zeros(sum(chunks)),
                       wall=compile_time + chunk_s * len(chunks), compile_time=compile_time,
                       steps=steps_per_epoch)
    ends = compile_time + chunk_s * np.arange(1, len(chunks) + 1)
    trial.epochs["wall_time"] = np.repeat(ends, chunks)
    trial.meta["env_steps"] = steps_per_epoch * sum(chunks)  # per seed, at the last epoch
    return trial


@pytest.mark.parametrize("chunks", [(1, 1, 1), (3, 3, 3), (4, 4, 2), (5, 1)])
def test_steps_per_second_counts_only_the_steps_after_the_first_chunk(chunks):
    study = scaling.get_study("smoke")
    trials = [chunked_trial(study, s, chunks) for s in range(2)]
    # After the first chunk's end: the later chunks' epochs, 2 s per chunk, 2 seeds
    expected = 1000 * sum(chunks[1:]) * 2 / (2.0 * (len(chunks) - 1))
    assert scaling.steps_per_second(trials) == pytest.approx(expected)


def test_steps_per_second_of_one_chunk_falls_back_to_wall_minus_compile():
    study = scaling.get_study("smoke")
    trials = [chunked_trial(study, s, (5,)) for s in range(3)]  # 5 epochs, all at t = 6 s
    # 5 epochs of 1000 steps, 3 seeds, in 6 s wall minus 4 s compile
    assert scaling.steps_per_second(trials) == pytest.approx(5 * 1000 * 3 / 2.0)


def test_unknown_study_is_a_one_line_error(capsys):
    assert cli_main(["scaling", "--study", "nope"]) == 2
    assert "unknown scaling study 'nope'" in capsys.readouterr().err


def test_time_to_competence_columns_known_answer_with_censoring():
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(5)))
    point = study.points[0]
    fast = [[0.6, 0.95, 1.0]] * 5  # reach: 0.5 at 1000 steps, 0.9 at 2000
    slow = [[0.0, 0.6, 0.8]] * 5  # 0.5 at 2000; 0.9 never (censored at 3000)
    trials = ([fake_trial(study, point.task_id, "curious", s, c) for s, c in enumerate(fast)]
              + [fake_trial(study, point.task_id, proto.DEFAULT_BASELINE, s, c)
                 for s, c in enumerate(slow)])
    rows = {r["agent"]: r for r in scaling.result_rows(study, trials) if r["series"] ==
            point.series}
    cur, base = rows["curious"], rows[proto.DEFAULT_BASELINE]
    assert (cur["t50"], cur["t50_censored"], cur["t50_mark"]) == (1000.0, False, "▲")
    assert (cur["t90"], cur["t90_censored"], cur["t90_mark"]) == (2000.0, False, "▲")
    assert (base["t90"], base["t90_censored"], base["t90_mark"]) == (3000.0, True, "")
    md = scaling.results_markdown(study, list(rows.values()))
    assert ">3k" in md and "reach: env steps to 0.9" in md


def test_failed_seeds_are_counted_and_an_all_failed_cell_is_marked_failed():
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(5)))
    point = study.points[0]
    trials = [fake_trial(study, point.task_id, "curious", s, [0.2, 0.8]) for s in range(4)]
    failed = [fake_trial(study, point.task_id, "curious", 4, [0.0]),
              *[fake_trial(study, point.task_id, proto.DEFAULT_BASELINE, s, [0.0])
                for s in range(5)]]
    for t in failed:  # diverged in their first epoch, as the store records it
        t.meta["failed_epoch"] = 1
    rows = scaling.result_rows(study, trials, failed)[:2]  # the distractor series' point
    assert [(r["agent"], r["seeds"], r["failed"]) for r in rows] == [
        ("curious", 4, 1), (proto.DEFAULT_BASELINE, 0, 5)]
    assert rows[0]["final"] == pytest.approx(0.8)  # over the finished seeds only
    assert rows[0]["final_mark"] == stats.NO_BASELINE  # the baseline has no finished seed
    assert rows[1]["final_mark"] == rows[1]["t50_mark"] == "failed"
    md = scaling.results_markdown(study, rows)
    assert "| 4 + 1 failed |" in md and "| 0 + 5 failed | failed: every seed diverged |" in md


def test_scaling_rows_are_the_leaderboards_rows_with_p_columns_and_quartiles():
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(5)))
    point = study.points[0]
    # curious reaches 0.9 at epochs 1, 1, 2, 3, 4 (1000-4000 steps); the baseline never
    fast = [[0.95] * 4, [0.95] * 4, [0.5, 0.95, 1, 1], [0.5, 0.5, 0.95, 1], [0.5, 0.5, 0.5, 0.95]]
    trials = ([fake_trial(study, point.task_id, "curious", s, c) for s, c in enumerate(fast)]
              + [fake_trial(study, point.task_id, proto.DEFAULT_BASELINE, s, [0.2] * 4)
                 for s in range(5)])
    rows = {r["agent"]: r for r in scaling.result_rows(study, trials)
            if r["series"] == point.series}
    board = {r.agent: r for r in results.build_rows(trials, study.baseline)}
    cur = rows["curious"]
    assert (cur["final_p_better"], cur["final_p_worse"]) == board["curious"].final_p
    assert (cur["auc_p_better"], cur["auc_p_worse"]) == board["curious"].auc_p
    assert cur["t90_p_earlier"] == pytest.approx(1 / 252)  # every seed earlier
    assert (cur["t90"], cur["t90_q25"], cur["t90_q75"]) == (2000.0, 1000.0, 3000.0)
    base = rows[proto.DEFAULT_BASELINE]
    assert (base["t90"], base["t90_censored"], base["t90_q75"]) == (4000.0, True, 4000.0)
    assert np.isnan(base["t90_p_earlier"])  # the baseline is not tested against itself
    header = scaling.to_csv(list(rows.values()), scaling.RESULT_COLUMNS).splitlines()[0]
    assert {"final_p_better", "auc_p_worse", "t90_p_earlier", "t50_p_later",
            "t90_q25"} <= set(header.split(","))


def test_scaling_tables_refuse_a_repeated_seed_and_skip_other_budgets():
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(2)))
    point = study.points[0]
    trials = [fake_trial(study, point.task_id, "curious", s, [0.5]) for s in range(2)]
    other = dataclasses.replace(study, train=dataclasses.replace(study.train, n_epochs=3))
    elsewhere = fake_trial(other, point.task_id, "curious", 0, [1.0])
    rows = scaling.result_rows(study, trials + [elsewhere])
    assert rows[0]["seeds"] == 2 and rows[0]["final"] == pytest.approx(0.5)
    twice = fake_trial(study, point.task_id, "curious", 0, [0.7])
    twice.meta["trial_id"] = "another-config"
    with pytest.raises(UserError, match="seed 0 appears in 2 trials"):
        scaling.result_rows(study, trials + [twice])


def test_results_figure_draws_log_log_times_and_the_ratio(tmp_path):
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(2)))
    trials = [fake_trial(study, task, agent, s, [0.3, 0.95])
              for task in study.tasks for agent in study.agents for s in study.seeds]
    path = scaling_figures.results_figure(study, scaling.result_rows(study, trials),
                                          tmp_path / "results.png")
    assert path.stat().st_size > 10_000


def test_growth_exponent_known_answer_with_a_bootstrap_ci():
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(5)))
    two, three = (p for p in study.points if p.series == proto.DISTRACTORS)  # N = 2 and 3

    def reaching_at(epoch):  # reach's success first reaches 0.9 at `epoch` (1000 steps each)
        return [0.0] * (epoch - 1) + [0.95] * (5 - epoch)

    trials = [fake_trial(study, point.task_id, agent, s, reaching_at(e))
              for point, epochs in ((two, (1, 2, 2, 2, 3)), (three, (2, 3, 3, 3, 4)))
              for agent in study.agents for s, e in enumerate(epochs)]
    rows = {(r["series"], r["agent"]): r for r in scaling.growth_exponents(study, trials,
                                                                           n_resamples=500)}
    row = rows[proto.DISTRACTORS, "curious"]
    assert row["points"] == 2 and row["exponent"] == pytest.approx(1.0)  # medians 2k, 3k
    assert row["lo"] < 1.0 < row["hi"] and not row["censored"]
    table = scaling.growth_markdown(study, list(rows.values()))
    assert "| distractors | curious | 2 | 1.00 |" in table
    # One seed left at a point (the others diverged): the slope, and no CI to bootstrap.
    lonely = [t for t in trials if t.meta["task"] != three.task_id or t.meta["seed"] == 0]
    rows = {(r["series"], r["agent"]): r for r in scaling.growth_exponents(study, lonely,
                                                                           n_resamples=500)}
    row = rows[proto.DISTRACTORS, "curious"]
    assert row["exponent"] == pytest.approx(0.0) and np.isnan(row["lo"])  # medians 2k, 2k
    assert "none (a point with one seed)" in scaling.growth_markdown(study, [row])


def test_primary_test_is_bonferroni_corrected_over_the_points_with_a_choice(tmp_path):
    measure = proto.PrimaryMeasure(("reach",), 0.9, "curious", proto.DEFAULT_BASELINE)
    study = dataclasses.replace(scaling.get_study("smoke"), seeds=tuple(range(5)),
                                primary=measure)
    one, two, three = (next(p for p in study.points if p.n_modules == n) for n in (1, 2, 3))

    def reaching_at(epoch):  # reach first reaches 0.9 at `epoch` (1000 steps each), of 4
        return [0.0] * (epoch - 1) + [0.95] * (5 - epoch) if epoch <= 4 else [0.0] * 4

    # N = 2: complete separation (p = 1/252 < 0.01 / 2); N = 3: curious one seed earlier;
    # N = 1: the same times for both (reported, not tested).
    plan = {two: ((1, 1, 2, 2, 2), (3, 3, 4, 4, 5)), three: ((1, 2, 2, 3, 5), (2, 2, 3, 3, 5)),
            one: ((1, 1, 1, 1, 1), (1, 1, 1, 1, 1))}
    trials = [fake_trial(study, p.task_id, agent, s, reaching_at(e))
              for p, times in plan.items() for agent, epochs in zip(study.agents, times)
              for s, e in enumerate(epochs)]
    rows = {r["n_modules"]: r for r in scaling.primary_tests(study, trials)}
    assert sorted(rows) == [1, 2, 3]  # one row per task, though N = 2 is in both series
    assert rows[2]["p_earlier"] == pytest.approx(1 / 252) and rows[2]["significant"]
    assert rows[2]["alpha"] == pytest.approx(0.005)
    assert (rows[2]["median"], rows[2]["baseline_median"]) == (2000.0, 4000.0)
    assert rows[3]["tested"] and not rows[3]["significant"] and rows[3]["p_earlier"] > 0.005
    assert not rows[1]["tested"] and np.isnan(rows[1]["p_earlier"]) and not rows[1]["significant"]
    assert all(r["complete"] for r in rows.values())
    md = scaling.primary_markdown(study, list(rows.values()))
    assert "Bonferroni-corrected over those 2 points" in md and "significant at p < 0.005" in md
    assert "| 1 | `PointPush-Standin-1A-v1` |" in md and "not tested" in md
    assert "Not the pre-registered look" not in md
    # A point missing: the page says it is not yet the look.
    partial = [t for t in trials if t.meta["task"] != three.task_id]
    md = scaling.primary_markdown(study, scaling.primary_tests(study, partial))
    assert "**Not the pre-registered look:** 2 of 3 points" in md
    # A study's primary measure is the scaling report's, not the leaderboard's (uncorrected).
    assert scaling.primary_tests(dataclasses.replace(study, primary=None), trials) == []


def test_the_allocation_study_declares_its_primary_measure_and_the_leaderboard_leaves_it():
    study = scaling.get_study("allocation")
    assert study.primary == proto.PrimaryMeasure(("reach",), 0.9, "curious",
                                                 proto.DEFAULT_BASELINE, alpha=0.01)
    assert sum(p.n_modules > 1 for p in study.points) == 4  # alpha 0.0025 per point
    assert results.registered_primary(study.name, study.version) is None


def test_a_study_with_another_agent_runs_its_cells_and_ranks_it_beside_its_own():
    study = scaling.with_agents(scaling.get_study("smoke"), ("inverse-competence",))
    assert study.agents == ("curious", proto.DEFAULT_BASELINE, "inverse-competence")
    assert {c.agent_name for c in study.cells()} == set(study.agents)
    own = scaling.get_study("smoke")
    assert set(own.cells()) <= set(study.cells())  # the study's own cells are unchanged
    point = study.points[0]
    trials = [fake_trial(study, point.task_id, agent, s, [0.5, 1.0])
              for agent in study.agents for s in study.seeds]
    rows = scaling.result_rows(study, trials)
    assert {r["agent"] for r in rows} == set(study.agents)
    mine = [r for r in rows if r["agent"] in own.agents]  # compared as CSV: NaN != NaN
    assert (scaling.to_csv(scaling.result_rows(own, trials), scaling.RESULT_COLUMNS)
            == scaling.to_csv(mine, scaling.RESULT_COLUMNS))


def test_an_unknown_extra_agent_is_a_one_line_error(capsys):
    assert cli_main(["scaling", "--study", "smoke", "--agent", "nope"]) == 2
    assert "unknown agent 'nope'" in capsys.readouterr().err


def test_csv_keeps_p_values_and_alpha_at_full_precision():
    # The smallest exact p of 10 vs 10 seeds and the Bonferroni alpha over 4 points: rounded to
    # 3 decimals they read 0.000 and 0.003, and p = 0.0036 would read as 0.004.
    p_min, alpha, p = 1 / 184_756, 0.01 / 4, 0.0035506289376258417
    rows = [dict(n_modules=16, p_earlier=np.float64(p_min), alpha=alpha, median=np.nan),
            dict(n_modules=8, p_earlier=p, alpha=alpha, median=160000.0)]
    lines = scaling.to_csv(rows, ("n_modules", "p_earlier", "alpha", "median")).splitlines()
    assert [[float(v) for v in line.split(",")][1:3] for line in lines[1:]] == [[p_min, alpha],
                                                                                 [p, alpha]]
    assert lines[1].endswith(",nan") and lines[2].endswith(",160000.0")


def test_store_folder_is_made_as_by_run_or_a_one_line_error(tmp_path, monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(scaling, "main", lambda study, store, *a, **k: seen.append(store) or [])
    dirs = ["--out", str(tmp_path / "out"), "--work-dir", str(tmp_path / "w")]
    store = tmp_path / "new" / "deeper" / "records.sqlite"
    assert cli_main(["scaling", "--study", "smoke", "--store", str(store), *dirs]) == 0
    assert store.parent.is_dir() and seen == [str(store)]
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert cli_main(["scaling", "--study", "smoke", "--store", str(blocker / "records.sqlite"),
                     *dirs]) == 2
    err = capsys.readouterr().err
    assert "cannot write to the store's directory" in err and len(err.strip().splitlines()) == 1
