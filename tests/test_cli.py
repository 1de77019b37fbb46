"""The curious-bench CLI: the smoke protocol end to end, kill-and-rerun, and bad inputs.

One module fixture runs the smoke protocol in a subprocess that kills itself right after the
store commits its first cell (tests/signal_after_first_cell.py: an exact kill point, not a race),
and reruns it; every test then reads that one store (JAX's persistent compile cache, shared with
the subprocess, makes reruns of this file fast).
"""

import dataclasses
import os
import signal
import sqlite3
import subprocess
import sys

import jax
import pytest

from curious_bench import cli
from curious_bench import protocol as proto
from curious_bench.baselines import agents
from curious_bench.store import Store

SMOKE = proto.get_protocol("smoke")
N_SEEDS = len(SMOKE.seeds)


def _finished(store_path, status="finished"):
    if not store_path.exists():
        return {}
    try:
        con = sqlite3.connect(f"file:{store_path}?mode=ro", uri=True)
        rows = con.execute("SELECT trial_id, wall_time FROM trials WHERE status = ?", [status])
        out = dict(rows.fetchall())
        con.close()
        return out
    except sqlite3.OperationalError:  # schema not created yet
        return {}


def _signal_after_first_cell(cli_child, argv, log, name="KILL"):
    """`curious-bench ARGV` in a child that sends itself SIG`name` right after the store
    commits its first finished cell (tests/signal_after_first_cell.py)."""
    return cli_child(argv, log, "signal_after_first_cell", CURIOUS_BENCH_TEST_SIGNAL=name)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory, cli_child):
    root = tmp_path_factory.mktemp("smoke")
    store, work = root / "results.sqlite", root / "work"
    argv = ["run", "--protocol", "smoke", "--store", str(store), "--work-dir", str(work)]
    code = _signal_after_first_cell(cli_child, argv, root / "child.log")
    log = (root / "child.log").read_text()[-2000:]
    assert code == -signal.SIGKILL, log
    before = _finished(store)
    assert len(before) == N_SEEDS, log  # exactly the first cell, and nothing after it
    assert len(_finished(store, "running")) == N_SEEDS * (len(SMOKE.cells()) - 1)
    assert cli.main(argv) == 0
    return dict(store=store, work=work, root=root, before=before)


@pytest.mark.slow
def test_kill_and_rerun_loses_nothing_and_duplicates_nothing(smoke_run):
    after = _finished(smoke_run["store"])
    # Every trial finished before the kill is still there, untouched (skipped, not rerun).
    for trial, wall in smoke_run["before"].items():
        assert after[trial] == wall
    expected = {proto.trial_id(c, s) for c in SMOKE.cells() for s in c.seeds}
    assert set(after) == expected
    with Store(smoke_run["store"], create=False) as s:
        assert s.count("trials") == len(expected)
        assert s.count("epochs") == len(expected) * SMOKE.train.n_epochs
        dupes = s.con.execute("SELECT trial_id, epoch, COUNT(*) c FROM epochs "
                              "GROUP BY trial_id, epoch HAVING c > 1").fetchall()
        assert dupes == []
    # A second rerun finds nothing to do and writes nothing.
    argv = ["run", "--protocol", "smoke", "--store", str(smoke_run["store"]), "--work-dir",
            str(smoke_run["work"])]
    assert cli.main(argv) == 0
    assert _finished(smoke_run["store"]) == after


@pytest.mark.slow
@pytest.mark.parametrize("name", ["INT", "TERM"])
def test_a_signal_stops_the_run_with_one_line_and_a_rerun_finishes_it(tmp_path, cli_child,
                                                                      name):
    """Ctrl-C (SIGINT) or SIGTERM right after the first cell is stored: one line that says what
    finished, what resumes and how to rerun, no traceback, exit 128 + the signal; the store
    keeps the first cell, and a rerun finishes every trial exactly once."""
    store, work = tmp_path / "results.sqlite", tmp_path / "work"
    argv = ["run", "--protocol", "smoke", "--store", str(store), "--work-dir", str(work)]
    code = _signal_after_first_cell(cli_child, argv, tmp_path / "child.log", name)
    log = (tmp_path / "child.log").read_text()
    assert code == 128 + signal.Signals["SIG" + name], log
    assert "Traceback" not in log, log
    (line,) = [ln for ln in log.splitlines() if ln.startswith("curious-bench:")]
    n_trials = N_SEEDS * len(SMOKE.cells())
    assert line.startswith(f"curious-bench: interrupted by SIG{name}: {N_SEEDS} of "
                           f"{n_trials} trials ended in {store}"), line
    assert f"rerun: curious-bench run --protocol smoke --store {store}" in line, line
    before = _finished(store)
    assert len(before) == N_SEEDS
    if name == "TERM":
        return  # the rerun is the same as after SIGINT
    assert cli.main(argv) == 0
    after = _finished(store)
    assert set(after) == {proto.trial_id(c, s) for c in SMOKE.cells() for s in c.seeds}
    assert all(after[t] == wall for t, wall in before.items())
    with Store(store, create=False) as s:
        assert s.count("epochs") == n_trials * SMOKE.train.n_epochs  # every trial once


def test_help_shows_each_option_as_prose(capsys, monkeypatch):
    """Each option's help is its docstring entry as one paragraph: no line break mid-sentence
    (tyro keeps a break before a line that starts with a non-letter)."""
    import docstring_parser

    monkeypatch.setenv("COLUMNS", "1000")  # so the formatter wraps nothing
    for name, fn in cli.COMMANDS.items():
        with pytest.raises(SystemExit):
            cli.main([name, "--help"])
        out = capsys.readouterr().out
        for param in docstring_parser.parse(cli.unwrap_args(fn.__doc__)).params:
            text = " ".join(param.description.split())
            assert "\n" not in param.description and text in out, (name, param.arg_name)


def test_help_gives_one_default_per_option_readable_metavars_every_protocol_and_no_times(
        capsys, monkeypatch):
    import re

    monkeypatch.setenv("COLUMNS", "1000")
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert "`curious-bench run` alone runs the default benchmark" in capsys.readouterr().out
    for name in cli.COMMANDS:
        with pytest.raises(SystemExit):
            cli.main([name, "--help"])
        out = capsys.readouterr().out
        assert "{None}" not in out and "[STR [STR" not in out, name
        for line in out.splitlines():  # one option per line at this width
            assert line.count("(default:") <= 1, (name, line)
        assert not re.search(r"\b(minutes?|hours?)\b|\d(\.\d+)?x faster", out), name
        if name == "run":
            for protocol in proto.list_protocols():
                assert re.search(rf"\b{re.escape(protocol)}\b", out), protocol


def test_smoke_end_to_end_leaderboard(smoke_run):
    out = smoke_run["root"] / "board"
    assert cli.main(["leaderboard", "--store", str(smoke_run["store"]), "--out-dir",
                     str(out)]) == 0
    md = (out / "leaderboard.md").read_text()
    csv_text = (out / "leaderboard.csv").read_text()
    html = (out / "leaderboard.html").read_text()
    for agent in agents.list_agents():
        assert f"| {agent} |" in md
        assert f",{agent}," in csv_text
        assert agent in html
    assert "baseline" in md  # muvfa-random is marked as the baseline
    figures = sorted((out / "figures").glob("*.png"))
    # learning curves, the per-module means over seeds (the stand-in has two achievable
    # modules, so a developmental order), and one per-module run of each agent
    assert len(figures) == 2 + len(agents.list_agents())
    assert len([f for f in figures if f.name.endswith("_development.png")]) == 1
    for fig in figures:
        assert f'src="figures/{fig.name}"' in html and fig.stat().st_size > 1000
        assert f"](figures/{fig.name})" in md  # the markdown page shows them too
    records = (out / "records.csv").read_text().splitlines()
    assert len(records) == 1 + len(agents.list_agents()) * N_SEEDS * SMOKE.train.n_epochs


def test_list_shows_tasks_agents_protocols(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for name in [proto.STANDIN_TASK, *agents.list_agents(), *proto.list_protocols()]:
        assert name in out
    for p in proto.retired_protocols():
        assert f"  {p.name} (v{p.version}): " in out


def _one_line_error(capsys, argv, message):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("curious-bench: error:"), err
    assert message in err, err


def test_bad_run_inputs(capsys, tmp_path):
    store = ["--store", str(tmp_path / "r.sqlite"), "--work-dir", str(tmp_path / "w")]
    _one_line_error(capsys, ["run", "--task", "Nope-v1", *store], "unknown task 'Nope-v1'")
    _one_line_error(capsys, ["run", "--agent", "nope", *store], "unknown agent 'nope'")
    _one_line_error(capsys, ["run", "--n-seeds", "0", *store], "zero seeds")
    quick = ["run", "--protocol", "quick"]  # 32 episodes of 50 steps per cycle
    _one_line_error(capsys, [*quick, "--batch-size", "2001", "--buffer-episodes", "40", *store],
                    "batch_size (2001) is larger than the replay buffer")
    _one_line_error(capsys, [*quick, "--buffer-episodes", "4", *store],
                    "buffer_episodes (4) must hold at least one cycle's n_envs (32)")
    _one_line_error(capsys, ["run", "--buffer-episodes", "40", *store],  # the default: 256
                    "buffer_episodes (40) must hold at least one cycle's n_envs (256)")
    assert not (tmp_path / "r.sqlite").exists()  # nothing was created for bad inputs


@pytest.mark.parametrize("flag", ["--n-epochs", "--cycles-per-epoch", "--n-updates", "--n-envs",
                                  "--batch-size", "--buffer-episodes", "--n-eval",
                                  "--chunk-epochs", "--host-devices"])
@pytest.mark.parametrize("value", ["0", "-3"])
def test_every_budget_override_below_one_is_one_line_and_creates_nothing(capsys, tmp_path, flag,
                                                                         value):
    # A budget field is validated by TrainConfig itself (it names the field); the run's own
    # flags by the CLI (it names the flag).
    store = ["--store", str(tmp_path / "r.sqlite"), "--work-dir", str(tmp_path / "w")]
    field = flag.removeprefix("--").replace("-", "_")
    name = {"--chunk-epochs": "--chunk-epochs)", "--host-devices": flag}.get(flag, field)
    _one_line_error(capsys, ["run", "--protocol", "smoke", flag, value, *store],
                    f"{name} must be >= 1, got {value}")
    assert not (tmp_path / "r.sqlite").exists() and not (tmp_path / "w").exists()


def test_the_budget_flags_are_trainconfigs_fields():
    from curious_bench.baselines.train import TrainConfig

    assert ([f.name for f in dataclasses.fields(cli.BudgetOverrides)]
            == [f.name for f in dataclasses.fields(TrainConfig)])
    assert cli.given(cli.BudgetOverrides(n_epochs=3, her_k=0)) == {"n_epochs": 3, "her_k": 0}


@pytest.mark.parametrize("flag", ["--max-retries", "--num-cpus", "--num-gpus"])
def test_scaling_flags_below_zero_are_one_line(capsys, tmp_path, flag):
    args = ["scaling", "--study", "smoke", "--out", str(tmp_path / "o"), "--work-dir",
            str(tmp_path / "w"), flag, "-1"]
    _one_line_error(capsys, args, f"{flag} must be >= 0, got -1")
    assert not (tmp_path / "o" / "records.sqlite").exists()


@pytest.mark.parametrize("flag", ["--max-retries", "--num-cpus", "--num-gpus"])
def test_run_takes_the_same_executor_flags(capsys, tmp_path, flag):
    store = ["--store", str(tmp_path / "r.sqlite"), "--work-dir", str(tmp_path / "w")]
    _one_line_error(capsys, ["run", "--protocol", "smoke", flag, "-1", *store],
                    f"{flag} must be >= 0, got -1")
    assert not (tmp_path / "r.sqlite").exists()


def test_host_devices_are_one_line_errors_where_they_cannot_apply(capsys, tmp_path,
                                                                  monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", ""))  # restored afterwards
    jax.devices()  # this process's CPU backend has started, with one device
    store = ["--store", str(tmp_path / "r.sqlite"), "--work-dir", str(tmp_path / "w")]
    _one_line_error(capsys, ["run", "--protocol", "smoke", "--host-devices", "2", "--executor",
                             "ray", *store], "--host-devices applies to the local executor")
    # The backend started with one device: the flag cannot take effect any more.
    _one_line_error(capsys, ["run", "--protocol", "smoke", "--host-devices", "2", *store],
                    "JAX's CPU backend had already started with 1 device(s)")
    assert not (tmp_path / "r.sqlite").exists()


def test_address_without_ray_is_one_line(capsys, tmp_path):
    store = ["--store", str(tmp_path / "r.sqlite"), "--work-dir", str(tmp_path / "w")]
    _one_line_error(capsys, ["run", "--protocol", "smoke", "--address", "auto", *store],
                    "--address is only for --executor ray")
    assert not (tmp_path / "r.sqlite").exists()


def test_foreign_store_is_refused_and_untouched(capsys, tmp_path):
    foreign = tmp_path / "mine.sqlite"
    foreign.write_text("not a database\n")
    _one_line_error(capsys, ["run", "--store", str(foreign), "--work-dir", str(tmp_path / "w")],
                    "not a curious_bench results store")
    _one_line_error(capsys, ["leaderboard", "--store", str(foreign), "--out-dir",
                             str(tmp_path / "b")], "not a curious_bench results store")
    assert foreign.read_text() == "not a database\n"


def test_unwritable_output_directory(capsys, smoke_run, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    _one_line_error(capsys, ["leaderboard", "--store", str(smoke_run["store"]), "--out-dir",
                             str(blocker / "board")], "cannot write to output directory")


def test_errors_print_their_first_line_only(capsys, monkeypatch):
    def bad_input() -> None:
        raise cli.CliError("the first line\nand details nobody asked for")

    monkeypatch.setitem(cli.COMMANDS, "list", bad_input)
    _one_line_error(capsys, ["list"], "the first line")


def test_a_bug_keeps_its_traceback(monkeypatch):
    def buggy() -> None:
        return {}["missing"]

    monkeypatch.setitem(cli.COMMANDS, "list", buggy)
    with pytest.raises(KeyError, match="missing"):
        cli.main(["list"])


def test_console_script_exits_nonzero():
    res = subprocess.run([sys.executable, "-m", "curious_bench.cli", "run", "--task", "Nope-v1"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [res.stderr.strip()]
    assert "unknown task" in res.stderr


@pytest.mark.parametrize("script, argv, message", [
    ("cholesky_ab", ["--batch", "100"], "--batch above 64 risks the batched-LAPACK deadlock"),
    ("scripted_settings", ["--timestep", "0"], "timestep must be > 0.0, got 0.0"),
    ("train_throughput", ["--repeats", "0"], "--repeats must be >= 1, got 0"),
    ("developmental", ["--out", "x.json", "--chunk-epochs", "0"], "--chunk-epochs must be >= 1"),
])
def test_a_benchmark_script_refuses_bad_input_in_one_line(benchmark_script, capsys, script,
                                                          argv, message):
    """The scripts' options are typed configs parsed as the CLI's are: a bad value is one line
    and exit status 2, before anything is built or timed."""
    assert benchmark_script(script).main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"benchmarks/{script}.py: error: ") and message in err
    assert len(err.splitlines()) == 1


def test_render_refuses_an_unknown_video_kind_before_loading_anything(tmp_path, capsys):
    # No store exists here: the suffix is checked first, in one line.
    assert cli.main(["render", "--trial-id", "x", "--out", str(tmp_path / "clip.avi"),
                     "--store", str(tmp_path / "none.sqlite")]) == 2
    assert "the video must be a .gif or an .mp4, got .avi" in capsys.readouterr().err
