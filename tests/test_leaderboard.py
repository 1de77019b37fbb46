"""Leaderboard grouping, marks and tables from a synthetic store (no training)."""

import csv
import dataclasses
import io
import json

import numpy as np
import pytest

from curious_bench import leaderboard as lb
from curious_bench import protocol as proto
from curious_bench import results as res
from curious_bench import stats
from curious_bench.core.errors import UserError
from curious_bench.store import Store, to_json

BUDGET = proto.BUDGETS["smoke"]
OTHER_BUDGET = dataclasses.replace(BUDGET, n_epochs=3)


def _trial(store, agent, seed, final, *, protocol="smoke", version=1, budget=BUDGET,
           modules=(0.5, 0.5), tag="", curve=None, cell="c", wall=10.0, probs=None,
           device="1 x cpu:cpu"):
    """One finished trial whose last epoch has achievable success `final`; `curve`: optional
    per-epoch (reach, push0) success, one pair per epoch (default: `modules` every epoch);
    `probs`: optional per-epoch selection probabilities (reach, push0, distract0)."""
    tid = f"{protocol}-{version}-{proto.budget_digest(budget)}-{agent}-{seed}{tag}"
    config = {"train": proto.jsonable(budget), "seed": seed, "tag": tag}
    curve = [modules, modules] if curve is None else curve
    n = len(curve)
    trial = dict(trial_id=tid, cell_id=cell, protocol=protocol, protocol_version=version,
                 task="PointPush-Standin-v1", agent=agent, seed=seed,
                 config_json=json.dumps(config), n_epochs=n,
                 module_names_json='["reach", "push0", "distract0"]',
                 achievable_json="[true, true, false]", env_steps=100 * n, wall_time=wall,
                 device=device)
    epochs = [dict(trial_id=tid, epoch=e + 1, env_steps=100 * (e + 1), wall_time=5.0 * (e + 1),
                   eval_success_mean=final * (e + 1) / n,
                   eval_success_json=to_json([*curve[e], np.nan]), metrics_json="{}",
                   **({} if probs is None else {"selector_probs_json": to_json(probs[e])}))
              for e in range(n)]
    store.write_results([trial], epochs)


@pytest.fixture
def store(tmp_path):
    with Store(tmp_path / "r.sqlite") as s:
        yield s


def test_different_budgets_and_versions_never_share_a_row(store):
    for seed in range(3):
        _trial(store, "curious", seed, 0.5)
        _trial(store, "curious", seed, 0.9, budget=OTHER_BUDGET)
        _trial(store, "curious", seed, 0.1, version=2)
    rows = res.build_rows(store.trials())
    assert len(rows) == 3 and all(r.seeds == 3 for r in rows)
    finals = {(r.version, r.budget): r.final for r in rows}
    assert finals == {(1, proto.budget_digest(BUDGET)): pytest.approx(0.5),
                      (1, proto.budget_digest(OTHER_BUDGET)): pytest.approx(0.9),
                      (2, proto.budget_digest(BUDGET)): pytest.approx(0.1)}


def test_a_repeated_seed_in_one_group_is_refused(store):
    _trial(store, "curious", 0, 0.5)
    _trial(store, "curious", 0, 0.6, tag="-agent-edited")  # another config, same group and seed
    with pytest.raises(ValueError, match="seed 0 appears in 2 trials"):
        res.build_rows(store.trials())


def test_custom_budgets_get_their_own_protocol_name():
    a = proto.single_cell(proto.STANDIN_TASK, "curious", (0,), n_epochs=3)
    b = proto.single_cell(proto.STANDIN_TASK, "curious", (0,), n_epochs=4)
    assert a.protocol.startswith("smoke-custom-") and a.protocol != b.protocol
    assert proto.single_cell(proto.STANDIN_TASK, "curious", (0,)).protocol == "smoke"


def test_marks_say_why_there_is_none(store):
    for seed in range(3):  # 3 vs 3: even complete separation gives p = 0.05 > 0.01
        _trial(store, "curious", seed, 0.9)
        _trial(store, "muvfa-random", seed, 0.1)
        _trial(store, "her-flat", seed, 0.9, budget=OTHER_BUDGET)  # no baseline at its budget
    rows = {(r.agent, r.budget): r for r in res.build_rows(store.trials())}
    assert rows[("curious", proto.budget_digest(BUDGET))].final_mark == stats.NOT_TESTABLE
    assert rows[("muvfa-random", proto.budget_digest(BUDGET))].final_mark == "baseline"
    assert rows[("her-flat", proto.budget_digest(OTHER_BUDGET))].final_mark == res.NO_BASELINE
    md = lb.to_markdown(list(rows.values()), lb.DEFAULT_BASELINE)
    assert "Student-t" in md and "too few seeds for alpha = 0.01" in md
    assert "wall time (s, the row's cells summed, incl. compile)" in md


def test_a_rows_wall_time_is_its_cells_summed_once_each(store):
    """Seeds run in two cells (a protocol's seed groups): the row costs both cells' time."""
    for seed in range(5):
        _trial(store, "curious", seed, 0.5, cell="a" if seed < 3 else "b",
               wall=100.0 if seed < 3 else 40.0)
    (row,) = res.build_rows(store.trials())
    assert row.wall_time == 140.0
    (line,) = csv.DictReader(io.StringIO(lb.to_csv([row])))
    assert float(line["cells_wall_time_s"]) == 140.0
    # A third cell whose every seed diverged still cost its time.
    first = store.trials()[0]
    diverged = dataclasses.replace(first, meta={**first.meta, "cell_id": "d", "seed": 9,
                                                "wall_time": 7.0, "failed_epoch": 2})
    (row,) = res.build_rows(store.trials(), failed=[diverged])
    assert row.wall_time == 147.0 and row.failed_epochs == (2,)


def test_a_row_names_every_device_its_seeds_ran_on(store):
    """A row whose seeds ran on two machines says so, with the seeds of each."""
    for seed in range(5):
        _trial(store, "curious", seed, 0.5, device="cpu A" if seed < 3 else "cpu B")
        _trial(store, "muvfa-random", seed, 0.5, device="cpu A")
    rows = {r.agent: r for r in res.build_rows(store.trials())}
    assert rows["curious"].device == "cpu A (3 seeds); cpu B (2 seeds)"
    assert rows["muvfa-random"].device == "cpu A"
    _trial(store, "her-flat", 0, 0.5, device="cpu A")
    _trial(store, "her-flat", 1, 0.5, device=None)  # a store row without a device
    (row,) = [r for r in res.build_rows(store.trials()) if r.agent == "her-flat"]
    assert row.device == "cpu A (1 seed); unknown device (1 seed)"


def test_enough_seeds_get_a_mark(store):
    for seed in range(5):  # 5 vs 5 fully separated: p = 1/252 < 0.01
        _trial(store, "curious", seed, 0.8 + 0.01 * seed)
        _trial(store, "muvfa-random", seed, 0.1 + 0.01 * seed)
    rows = {r.agent: r for r in res.build_rows(store.trials())}
    assert rows["curious"].final_mark == "▲" and rows["curious"].auc_mark == "▲"
    # the p behind each mark, both tails, exact: complete separation of 5 vs 5 is 1/252
    assert rows["curious"].final_p[0] == pytest.approx(1 / 252)
    assert rows["curious"].final_p[1] == pytest.approx(1.0)
    assert rows["curious"].auc_p[0] == pytest.approx(1 / 252)
    assert all(np.isnan(rows["muvfa-random"].final_p))  # the baseline is not tested
    csv_rows = {r["agent"]: r for r in csv.DictReader(io.StringIO(lb.to_csv(list(rows.values()))))}
    assert float(csv_rows["curious"]["auc_p_better"]) == pytest.approx(1 / 252)
    assert float(csv_rows["curious"]["final_p_worse"]) == pytest.approx(1.0)


def test_write_keeps_only_the_seeds_asked_for(store, tmp_path):
    for seed in range(6):
        _trial(store, "curious", seed, 0.8 + 0.01 * seed)
        _trial(store, "muvfa-random", seed, 0.1 + 0.01 * seed)
    paths = lb.write(store.path, tmp_path / "board", with_figures=False, seeds=(1, 2, 3))
    rows = list(csv.DictReader(io.StringIO(paths["csv"].read_text())))
    assert {r["seeds"] for r in rows} == {"3"}
    assert {r["seed"] for r in csv.DictReader(io.StringIO(paths["records"].read_text()))} == {
        "1", "2", "3"}
    with pytest.raises(UserError, match="with seeds \\[7\\]"):
        lb.write(store.path, tmp_path / "none", with_figures=False, seeds=(7,))


def test_per_module_success_ignores_unevaluated_seeds(store):
    _trial(store, "curious", 0, 0.5, modules=(0.2, np.nan))
    _trial(store, "curious", 1, 0.5, modules=(0.4, 0.6))
    (row,) = res.build_rows(store.trials())
    assert row.modules == {"reach": pytest.approx(0.3), "push0": pytest.approx(0.6)}


def test_write_draws_one_figure_set_per_budget(store, tmp_path):
    for seed in range(2):
        _trial(store, "curious", seed, 0.5)
        _trial(store, "curious", seed, 0.7, budget=OTHER_BUDGET)
    paths = lb.write(store.path, tmp_path / "board")
    curves = sorted((tmp_path / "board" / "figures").glob("*_curves.png"))
    assert len(curves) == 2
    assert len(paths["csv"].read_text().splitlines()) == 3  # header + one row per budget


def test_time_to_competence_known_answer_with_censoring(store, tmp_path):
    # curious: reach hits 0.5 at epoch 1 (100 steps) and 0.9 at epoch 2 (200); push0 never.
    # muvfa-random: reach 0.5 at 300, never 0.9 (censored at the 400-step budget).
    for seed in range(5):
        _trial(store, "curious", seed, 0.5,
               curve=[(0.6, 0.0), (0.9, 0.0), (1.0, 0.1), (1.0, 0.2)])
        _trial(store, "muvfa-random", seed, 0.3,
               curve=[(0.0, 0.0), (0.2, 0.0), (0.5, 0.0), (0.6, 0.1)])
    rows = {r.agent: r for r in res.build_rows(store.trials())}
    cur, rnd = rows["curious"].times, rows["muvfa-random"].times
    assert cur["reach", 0.5] == (100.0, False, "▲") and cur["reach", 0.9] == (200.0, False, "▲")
    assert rnd["reach", 0.5] == (300.0, False, "") and rnd["reach", 0.9] == (400.0, True, "")
    assert cur["push0", 0.5] == (400.0, True, "")  # both censored: tied, no mark
    md = lb.to_markdown(list(rows.values()), lb.DEFAULT_BASELINE)
    headline = md.split("## Every row")[0]
    assert "## smoke v1" in headline
    assert "reach to 0.5 / 0.9: 100 ▲ / 200 ▲" in headline  # curious's headline cell
    assert "reach to 0.5 / 0.9: 300 / >400" in headline
    assert "push0 to" not in headline  # no agent's median seed reached 0.5 on push0
    paths = lb.write(store.path, tmp_path / "board", with_figures=False)
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert {"t50_reach", "t90_reach_censored", "t90_reach_mark", "t90_reach_p_earlier"} <= set(
        header)
    # the p behind the marks: curious's 5 seeds all earlier than every baseline seed
    assert rows["curious"].time_p["reach", 0.5] == pytest.approx((1 / 252, 1.0))
    assert rows["curious"].time_p["push0", 0.5] == (1.0, 1.0)  # all censored: tied
    assert ("reach", 0.5) not in rows["muvfa-random"].time_p  # the baseline is not tested
    csv_rows = {r["agent"]: r for r in csv.DictReader(io.StringIO(paths["csv"].read_text()))}
    assert float(csv_rows["curious"]["t90_reach_p_earlier"]) == pytest.approx(1 / 252)
    assert float(csv_rows["curious"]["t90_reach_p_later"]) == pytest.approx(1.0)


def test_headline_shows_only_the_latest_version(store):
    for seed in range(2):
        _trial(store, "curious", seed, 0.5)
        _trial(store, "curious", seed, 0.1, version=2)
    md = lb.to_markdown(res.build_rows(store.trials()), lb.DEFAULT_BASELINE)
    headline, full = md.split("## Every row")
    assert "## smoke v2" in headline and "smoke v1" not in headline
    assert "smoke v1" in full and "smoke v2" in full


def test_headline_never_mixes_two_budgets_of_one_version(store):
    for seed in range(2):
        _trial(store, "curious", seed, 0.5)
        _trial(store, "muvfa-random", seed, 0.9, budget=OTHER_BUDGET)
    md = lb.to_markdown(res.build_rows(store.trials()), lb.DEFAULT_BASELINE)
    headline = md.split("## Every row")[0]
    assert headline.count("## smoke v1, budget") == 2


def test_row_numbers_known_answer(store):
    # Three seeds with final success 0.2, 0.5, 0.8 reached linearly over 2 epochs of 100 env
    # steps: AUC over env steps of the curve (final/2, final) is 0.75 * final.
    for seed, final in enumerate((0.2, 0.5, 0.8)):
        _trial(store, "curious", seed, final)
    (row,) = res.build_rows(store.trials())
    assert row.final == pytest.approx(0.5)
    assert row.final_ci == pytest.approx(4.302653 * 0.3 / np.sqrt(3), rel=1e-5)  # t(.975, 2)
    assert row.auc == pytest.approx(0.75 * 0.5)
    assert row.final_iqm == pytest.approx(0.5)  # trim 25 % of 3 values: none cut, mean
    assert row.auc_ci == pytest.approx(0.75 * row.final_ci, rel=1e-5)


def test_a_pre_registered_primary_measure_known_answer(store, tmp_path, monkeypatch):
    # The mean of reach and push0: curious's 0.8 then 1.0 reaches 0.9 at 200 steps; the
    # baseline's 0.5 then 0.6 never does (censored at 200): 5 vs 5 seeds fully separated.
    measure = proto.PrimaryMeasure(("reach", "push0"), 0.9, "curious", "muvfa-random")
    for module in (res, lb):  # the model tests it, the page says it
        monkeypatch.setattr(module, "registered_primary", lambda name, version: measure)
    five = dataclasses.replace(proto.get_protocol("smoke"), seeds=tuple(range(5)))
    for module in (res, lb):  # as if smoke declared 5 seeds
        monkeypatch.setattr(module, "get_protocol", lambda name, version=None: five)
    for seed in range(5):
        _trial(store, "curious", seed, 0.9, curve=[(0.9, 0.7), (1.0, 1.0)])
        _trial(store, "muvfa-random", seed, 0.6, curve=[(0.9, 0.1), (1.0, 0.2)])
    rows = {r.agent: r for r in res.build_rows(store.trials())}
    assert rows["curious"].primary == "t90(mean of reach, push0)"
    assert rows["curious"].primary_time == (200.0, False)
    assert rows["muvfa-random"].primary_time == (200.0, True)
    assert rows["curious"].primary_p == pytest.approx((1 / 252, 1.0))
    assert np.isnan(rows["muvfa-random"].primary_p).all()  # the baseline is not tested
    md = lb.to_markdown(list(rows.values()), lb.DEFAULT_BASELINE)
    assert ("**t90(mean of reach, push0)**, `curious` 200 vs `muvfa-random` >200" in md
            and "p = 0.004 that `curious` is earlier: significant at alpha = 0.01" in md)
    paths = lb.write(store.path, tmp_path / "board", with_figures=False)
    csv_rows = {r["agent"]: r for r in csv.DictReader(io.StringIO(paths["csv"].read_text()))}
    assert float(csv_rows["curious"]["primary_p_earlier"]) == pytest.approx(1 / 252)
    assert csv_rows["muvfa-random"]["primary_censored"] == "True"
    assert rows["curious"].primary_complete and csv_rows["curious"]["primary_complete"] == "True"


def test_a_primary_test_on_part_of_the_seeds_is_not_the_registered_look(store, monkeypatch):
    # smoke declares seeds 0 and 1; with seed 1 of the baseline missing the test is computed
    # but not announced as the pre-registered result.
    measure = proto.PrimaryMeasure(("reach",), 0.9, "curious", "muvfa-random")
    for module in (res, lb):  # the model tests it, the page says it
        monkeypatch.setattr(module, "registered_primary", lambda name, version: measure)
    for seed in (0, 1):
        _trial(store, "curious", seed, 0.9, curve=[(0.9, 0.7), (1.0, 1.0)])
    _trial(store, "muvfa-random", 0, 0.6, curve=[(0.9, 0.1), (1.0, 0.2)])
    rows = res.build_rows(store.trials())
    (tested,) = [r for r in rows if r.agent == "curious"]
    assert np.isfinite(tested.primary_p[0]) and not tested.primary_complete
    md = "\n".join(lb.primary_markdown(rows))
    assert ("not the pre-registered look, which needs both agents to have finished exactly "
            "the protocol's 2 seeds." in md and "alpha" not in md)
    # More seeds than declared (`--n-seeds 3` keeps the protocol's name) are not the look either
    for seed in (1, 2):
        _trial(store, "muvfa-random", seed, 0.6, curve=[(0.9, 0.1), (1.0, 0.2)])
    _trial(store, "curious", 2, 0.9, curve=[(0.9, 0.7), (1.0, 1.0)])
    (tested,) = [r for r in res.build_rows(store.trials()) if r.agent == "curious"]
    assert tested.seeds == 3 and not tested.primary_complete


def test_rows_of_a_protocol_without_a_primary_measure_have_none(store):
    for seed in range(2):
        _trial(store, "curious", seed, 0.5)
    (row,) = res.build_rows(store.trials())
    assert row.primary == "" and lb.primary_markdown([row]) == []


def test_module_selection_is_averaged_per_seed_over_the_run_and_at_the_end(store, tmp_path):
    uniform = [(1 / 3, 1 / 3, 1 / 3)] * 2
    _trial(store, "curious", 0, 0.5, probs=[(0.2, 0.4, 0.4), (0.6, 0.2, 0.2)])
    _trial(store, "curious", 1, 0.5, probs=[(0.4, 0.2, 0.4), (0.8, 0.1, 0.1)])
    for seed in range(2):
        _trial(store, "muvfa-random", seed, 0.5, probs=uniform)
    lines = lb.selection_markdown(res.group(store.trials()))
    assert lines[0] == "## Module selection"
    assert "| agent | reach | push0 | distractors (1, summed) |" in lines
    # per seed (run mean, last): reach (0.4, 0.6), (0.6, 0.8); push0 (0.3, 0.2), (0.15, 0.1);
    # distract0 (0.3, 0.2), (0.25, 0.1)
    assert "| curious | 0.50 / 0.70 | 0.23 / 0.15 | 0.28 / 0.15 |" in lines
    assert "| muvfa-random | 0.33 / 0.33 | 0.33 / 0.33 | 0.33 / 0.33 |" in lines
    assert "## Module selection" in lb.write(store.path, tmp_path / "b", with_figures=False)[
        "md"].read_text()


def test_no_selection_table_without_recorded_probabilities(store):
    _trial(store, "curious", 0, 0.5)
    assert lb.selection_markdown(res.group(store.trials())) == []


def test_developmental_order_counts_each_seeds_order(store, tmp_path):
    # seeds 0-2: reach reaches 0.5 in epoch 1, push0 in epoch 2; seed 3: both in epoch 2;
    # seed 4: only reach. To 0.9: reach in epoch 2 for seeds 0-3, nothing for seed 4.
    curves = 3 * [[(0.6, 0.1), (0.9, 0.5)]] + [[(0.1, 0.1), (0.9, 0.6)], [(0.6, 0.1), (0.7, 0.2)]]
    for seed, curve in enumerate(curves):
        _trial(store, "curious", seed, 0.5, curve=curve)
    trials = store.trials()
    assert [stats.passing_order(t, 0.5) for t in trials] == (
        3 * ["reach < push0"] + ["reach = push0", "reach"])
    lines = lb.order_markdown(res.group(trials))
    assert lines[0] == "## Developmental order"
    row = next(line for line in lines if line.startswith("| curious"))
    assert row == ("| curious | reach < push0 (3)<br>reach = push0 (1)<br>reach (1) | "
                   "reach (4)<br>none (1) |")
    paths = lb.write(store.path, tmp_path / "board")
    md = paths["md"].read_text()
    assert "## Developmental order" in md and "_development.png" in md
    assert (tmp_path / "board" / "figures").glob("*_development.png")


def test_a_headline_cell_with_fewer_seeds_than_its_task_label_says_how_many(store):
    for seed in range(3):
        _trial(store, "curious", seed, 0.5)
    for seed in range(2):
        _trial(store, "muvfa-random", seed, 0.5)
    (headline,) = lb.headlines(res.build_rows(store.trials()))
    ((label, (mine, theirs)),) = headline.rows
    assert "3 seeds" in label and headline.agents == ["curious", "muvfa-random"]
    assert theirs[-1] == "2 seeds" and not any("seeds" in part for part in mine)


def _faulted(store, agent, seed, reach, probs, lp, after_epochs=2):
    """A finished trial on reach + distract0 whose config faults reach after `after_epochs`."""
    tid = f"fault-{agent}-{seed}"
    n = len(reach)
    config = {"train": proto.jsonable(BUDGET), "seed": seed,
              "perturbation": {"module": "reach", "after_epochs": after_epochs,
                               "offset": [0.1, 0.1, 0.0]}}
    trial = dict(trial_id=tid, cell_id="c", protocol="smoke", protocol_version=1,
                 task="PointPush-Standin-v1", agent=agent, seed=seed,
                 config_json=json.dumps(config), n_epochs=n,
                 module_names_json='["reach", "distract0"]', achievable_json="[true, false]",
                 env_steps=100 * n, wall_time=1.0, device="1 x cpu:cpu")
    epochs = [dict(trial_id=tid, epoch=e + 1, env_steps=100 * (e + 1), wall_time=1.0 + e,
                   eval_success_mean=reach[e], eval_success_json=to_json([reach[e], np.nan]),
                   selector_probs_json=to_json([probs[e], 1 - probs[e]]),
                   lp_json=to_json([lp[e], 0.0]), metrics_json="{}") for e in range(n)]
    store.write_results([trial], epochs)


def test_around_the_fault_known_answer(store, tmp_path):
    from curious_bench import fault

    for seed in range(5):  # curious recovers in epoch 5 and re-focuses; random in epoch 6
        _faulted(store, "curious", seed, [1, 1, 0, 0.5, 0.95, 1], [0.3, 0.3, 0.7, 0.8, 0.5, 0.4],
                 [0.1, 0.0, 0.4, 0.3, 0.1, 0.0])
        _faulted(store, "muvfa-random", seed, [1, 1, 0, 0, 0.5, 0.9], [0.6] * 6, [0.0] * 6)
    groups = res.group(store.trials())
    trials = next(ts for k, ts in groups.items() if k.agent == "curious")
    spot = fault.fault_of(trials[0])
    assert spot == fault.Fault("reach", 2, 200.0)
    m = fault.seed_measures(trials[0], spot)
    assert (m["before"], m["after"], m["drop"]) == (1.0, 0.0, 1.0)
    assert m["mean_after"] == pytest.approx(0.6125) and m["doubled"] == 100.0
    assert m["share_before"] == pytest.approx(0.3) and m["lp_max_after"] == pytest.approx(0.4)
    random = fault.seed_measures(next(ts for k, ts in groups.items()
                                      if k.agent == "muvfa-random")[0], spot)
    assert np.isnan(random["doubled"])  # twice 0.6 exceeds 1: no share can double it
    s = {a: fault.summarize(a, ts, spot) for a, ts in
         (("curious", trials), ("muvfa-random", groups[res.key_of(trials[0])._replace(
             agent="muvfa-random")]))}
    assert s["curious"].recovery[0.9].steps.tolist() == [300.0] * 5
    assert s["muvfa-random"].recovery[0.9].steps.tolist() == [400.0] * 5
    ps = fault.comparisons(s["curious"], s["muvfa-random"])
    assert ps["t90 after the fault"] == pytest.approx(stats.min_pvalue(5, 5))
    text = "\n".join(lb.fault_markdown(groups, "muvfa-random"))
    assert "## Around the fault" in text and "unattainable" in text and "5/5" in text
    paths = lb.write(store.path, tmp_path / "out")
    assert any(p.name.endswith("_fault.png") for p in (tmp_path / "out/figures").iterdir())
    assert "Around the fault" in paths["md"].read_text()


def test_every_row_fits_a_page_and_links_the_csv_with_every_number(store):
    """A column with one value in every row (the device here) is one line above the table;
    the columns left out (IQM, per-module success) are in leaderboard.csv, linked."""
    for seed in range(2):
        _trial(store, "curious", seed, 0.5)
        _trial(store, "muvfa-random", seed, 0.9)
    md = lb.to_markdown(res.build_rows(store.trials()), lb.DEFAULT_BASELINE)
    every = md.split("## Every row")[1].split("\n## ")[0]
    table = [line for line in every.splitlines() if line.startswith("|")]
    assert "device: 1 x cpu:cpu" in every and "device" not in table[0]
    assert "IQM" not in table[0] and "agent" in table[0] and len(table) == 4
    assert "[leaderboard.csv](leaderboard.csv)" in every
    _trial(store, "her-flat", 0, 0.1, device="cpu B")  # two devices: the column stays
    md = lb.to_markdown(res.build_rows(store.trials()), lb.DEFAULT_BASELINE)
    table = [line for line in md.split("## Every row")[1].splitlines() if line.startswith("|")]
    assert "| device |" in table[0]
