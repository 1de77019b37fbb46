"""SIGINT and SIGTERM inside a running cell, on each physics backend: mid-chunk (a jitted chunk
in flight, on C with a physics call running on an XLA thread) and mid-checkpoint. Each stop is
one line and exit 130 / 143, with no traceback and no native crash at exit, the checkpoint
being written is finished (no orbax temporary folder is left) and a rerun resumes from it.
The stop points are exact (tests/signal_mid_cell.py), not races."""

import signal

import pytest

from curious_bench import cli

pytestmark = pytest.mark.slow  # minutes of compile and training: `-m "not slow"` skips it

# A tiny Fetch cell: the smoke budget on Reach alone, 2 seeds, 2 epochs.
ARGV = ["run", "--protocol", "smoke", "--task", "ModularFetch-1A-v2", "--agent", "muvfa-random",
        "--n-epochs", "2"]


@pytest.mark.parametrize("backend, name, at", [
    ("c", "TERM", "callback"), ("c", "INT", "checkpoint"),
    ("mjx", "TERM", "checkpoint"), ("mjx", "INT", "chunk")])
def test_a_signal_inside_a_cell_stops_it_cleanly(tmp_path, cli_child, backend, name, at):
    store, work = tmp_path / "results.sqlite", tmp_path / "work"
    argv = [*ARGV, "--backend", backend, "--store", str(store), "--work-dir", str(work)]
    code = cli_child(argv, tmp_path / "child.log", "signal_mid_cell",
                     CURIOUS_BENCH_TEST_SIGNAL=name, CURIOUS_BENCH_TEST_SIGNAL_AT=at)
    log = (tmp_path / "child.log").read_text()
    assert code == 128 + signal.Signals["SIG" + name], log[-3000:]
    for crash in ("Traceback", "Segmentation fault", "BLAS", "ERROR:absl"):
        assert crash not in log, log[-3000:]
    (line,) = [ln for ln in log.splitlines() if ln.startswith("curious-bench:")]
    assert line.startswith(f"curious-bench: interrupted by SIG{name}: 0 of 2 trials ended"), line
    leftovers = [p for p in work.rglob("*") if "tmp" in p.name]
    assert not leftovers, leftovers
    if at == "checkpoint":  # the checkpoint the signal came during was finished, and resumes
        assert any(p.name == "1" for p in work.rglob("*")), sorted(work.rglob("*"))
        assert cli.main(argv) == 0
