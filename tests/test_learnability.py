"""Learnability runs through one pipeline: the legacy records re-derived into a store, the
learnability protocols' single-module tasks, and the study tables read from stores."""

import dataclasses
import json
import pathlib

import numpy as np
import pytest
import synthetic

from curious_bench import cli, stats
from curious_bench import leaderboard as lb
from curious_bench import learnability as view
from curious_bench import protocol as proto
from curious_bench import store as st

LEGACY = pathlib.Path(__file__).parents[1] / "leaderboard" / "legacy" / "learnability"


@pytest.fixture
def importer(benchmark_script):
    return benchmark_script("import_legacy_records", "tools")


def _import(importer, tmp_path, *names):
    out = tmp_path / "legacy.sqlite"
    importer.main(["--out", str(out), *(str(LEGACY / n) for n in names)])
    return out


def test_a_legacy_record_becomes_one_finished_trial_per_seed(importer, tmp_path):
    record = json.loads((LEGACY / "learnability_push0.json").read_text())
    out = _import(importer, tmp_path, "learnability_push0.json")
    with st.Store(out, create=False) as store:
        trials = store.trials()
        assert store.count("trials") == record["identity"]["seeds"] == len(trials)
    for t in trials:
        seed = int(t.meta["seed"])
        assert t.meta["protocol"] == "legacy-learnability_push0"
        assert t.meta["task"] == "ModularFetch-Push0-v2" and t.module_names == ["push0"]
        np.testing.assert_array_equal(t.epochs["env_steps"], record["env_steps"])
        np.testing.assert_allclose(t.epochs["eval_success_mean"],
                                   [s[seed] for s in record["success"]])
        config = json.loads(t.meta["config_json"])
        assert config["legacy"]["seed_derivation"].startswith("jax.random.split")
        assert config["legacy"]["identity"] == record["identity"]
    with st.Store(out) as store:  # importing again adds nothing and rewrites nothing
        kept = store.write_results(*importer.rows(LEGACY / "learnability_push0.json",
                                                  LEGACY.parents[2]))
        assert kept == {t.meta["trial_id"] for t in trials}


def test_an_ablation_record_names_its_original_option(importer, tmp_path):
    out = _import(importer, tmp_path, "learnability_push0_original_grip_from_qpos.json")
    with st.Store(out, create=False) as store:
        tasks = {t.meta["task"] for t in store.trials()}
    assert tasks == {"ModularFetch-Push0-v2+original(grip_from_qpos)"}


def test_the_committed_legacy_store_holds_every_legacy_record(importer):
    """Every JSON record under leaderboard/legacy/learnability is in its store, unchanged."""
    paths = sorted(LEGACY.rglob("*.json"))
    with st.Store(LEGACY / "records.sqlite", create=False) as store:
        stored = {t.meta["trial_id"]: t for t in store.trials()}
    for path in paths:
        trials, epochs = importer.rows(path, LEGACY.parents[2])
        for row in trials:
            assert row["trial_id"] in stored, f"{path.name} seed {row['seed']} not imported"
            mine = [e["eval_success_mean"] for e in epochs if e["trial_id"] == row["trial_id"]]
            np.testing.assert_allclose(stored[row["trial_id"]].epochs["eval_success_mean"], mine)
    assert len(stored) == sum(json.loads(p.read_text())["identity"]["seeds"] for p in paths)


def test_the_study_table_reads_times_from_the_store(importer, tmp_path):
    name = "learner_efficiency/w128_b256_r13.json"
    record = json.loads((LEGACY / name).read_text())
    lines = view.study_table(view.read([_import(importer, tmp_path, name)])).splitlines()
    success = np.asarray(record["success"])
    section = lines[lines.index(next(x for x in lines
                                     if x == "### legacy-w128_b256_r13, physics mjx")):]
    for seed in range(success.shape[1]):
        t90 = stats.time_to_competence(success[:, seed, None], record["env_steps"], 0.9)
        su90 = stats.time_to_competence(success[:, seed, None], record["sample_updates"], 0.9)
        (row,) = [x for x in section if x.startswith(f"| {seed} |")]
        assert f"{su90.steps[0]:.3g} / {t90.steps[0] / 1000:.0f}k" in row.split(" | ")[2]
    mean = success.mean(1)
    t90 = stats.time_to_competence(mean[:, None], record["env_steps"], 0.9)
    (summary,) = [x for x in lines if x.startswith("| legacy-w128_b256_r13<br>")]
    assert f"| {record['flops_per_sample_update'] / 1e6:.2f} | 2 |" in summary
    assert f"/ {t90.steps[0] / 1000:.0f}k /" in summary.split(" | ")[5]


def test_the_epoch_table_says_how_far_a_short_group_got(importer, tmp_path):
    record = json.loads((LEGACY / "learnability_pickplace0.json").read_text())
    groups = view.read([_import(importer, tmp_path, "learnability_pickplace0.json",
                                 "learnability_push0.json")])
    lines = view.epoch_table(groups, len(record["env_steps"]) + 2).splitlines()
    assert f"(epoch {len(record['env_steps'])} of {len(record['env_steps']) + 2} so far)" in \
        lines[2]
    push = json.loads((LEGACY / "learnability_push0.json").read_text())["success"][5]
    assert view.epoch_table(groups, 6).splitlines()[3].endswith(
        f"| {' / '.join(f'{x:.2f}' for x in push)} | {np.mean(push):.2f} | - |")


def test_the_leaderboard_reads_the_legacy_store(importer, tmp_path):
    out = _import(importer, tmp_path, "learnability_push0.json",
                  "learnability_pickplace0_table50.json")
    paths = lb.write(out, tmp_path / "board", with_figures=False)
    text = paths["md"].read_text()
    assert "legacy-learnability_push0 v1" in text and "ModularFetch-PickPlace0T50-v2" in text


def test_learnability_protocols_train_one_module_to_their_stop_level():
    from curious_bench import tasks

    for name in ("learnability", "learnability-small"):
        p = proto.get_protocol(name)
        assert p.train.stop_at == 0.9
        for cell in p.cells():
            assert len(tasks.task_config(cell.task_id).modules) == 1
            assert proto.resolved_config(cell)["train"]["stop_at"] == 0.9
    small = proto.get_protocol("learnability-small").cells()[0]
    assert small.agent.actor_critic.hidden == (128, 128, 128) and small.train.batch_size == 256


def test_the_cli_writes_the_table_and_refuses_what_it_cannot_read(importer, tmp_path, capsys):
    store = _import(importer, tmp_path, "learnability_push0.json")
    out = tmp_path / "page" / "README.md"
    assert cli.main(["learnability", "--store", str(store), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# Learnability") and "legacy-learnability_push0<br>" in text
    assert f"`curious-bench learnability --store {store} --out {out}`" in text
    assert cli.main(["learnability", "--store", str(store), "--at-epoch", "6"]) == 0
    assert "| legacy-learnability_push0 | ModularFetch-Push0-v2, physics mjx | 2 | 570000 |" in \
        capsys.readouterr().out
    assert cli.main(["learnability", "--store", str(tmp_path / "none.sqlite")]) == 2
    assert cli.main(["learnability", "--store", str(store), "--protocol-prefix", "x"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"curious-bench: error: no results store at {tmp_path / 'none.sqlite'}",
                   f"curious-bench: error: no finished trials in {store} of protocols x*"]


def test_the_summary_carries_a_stopped_seed_on_to_the_last_seeds_end(tmp_path):
    """learnability-small's seeds each stop at 0.9 at their own epoch: the summary's mean curve
    holds each stopped seed at its last success, over the longest seed's epochs."""
    cell = proto.get_protocol("learnability-small").cells()[0]
    rates = np.linspace(0.08, 0.2, len(cell.seeds))  # seed i's success rises by rates[i] an epoch
    success = np.minimum(1.0, rates[:, None] * np.arange(1, 21))
    with st.Store(tmp_path / "r.sqlite") as store:
        synthetic.write(store, synthetic.cell_result(cell, success))
    groups = view.read([tmp_path / "r.sqlite"], prefix="learnability-small")
    (trials,) = groups.values()
    lengths = [len(t.epochs["epoch"]) for t in trials]
    assert len(set(lengths)) > 1 and max(lengths) < 20  # every seed stopped, at its own epoch
    longest = trials[int(np.argmax(lengths))]
    mean = np.mean([np.pad(t.epochs["eval_success_mean"], (0, max(lengths) - n), mode="edge")
                    for t, n in zip(trials, lengths)], axis=0)
    t90 = stats.time_to_competence(mean[:, None], longest.epochs["env_steps"], 0.9)
    (summary,) = [x for x in view.study_table(groups).splitlines()
                  if x.startswith("| learnability-small<br>")]
    cells = summary.split(" | ")
    assert f"/ {t90.steps[0] / 1000:.0f}k /" in cells[5] and not cells[5].startswith(">")
    assert cells[6].endswith(f", {mean[-1]:.2f} |")
    # A group whose seeds ran different numbers of epochs for another reason stays blank.
    cut = dataclasses.replace(trials[0], epochs={k: v[:3] for k, v in trials[0].epochs.items()})
    (row,) = [x for x in view.study_table({next(iter(groups)): [cut, *trials[1:]]}).splitlines()
              if x.startswith("| learnability-small<br>")]
    assert row.endswith("|  |  |  |")
