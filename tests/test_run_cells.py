"""tools/run_cells.sh: a protocol's cells one `curious-bench run` at a time, into one store."""

import os
import pathlib
import subprocess
import sys

from curious_bench import protocol as proto
from curious_bench import store as st

SCRIPT = pathlib.Path(__file__).parents[1] / "tools" / "run_cells.sh"


def _run(*args, cwd):
    # The venv's curious-bench and python first on PATH, as in an activated venv.
    env = {**os.environ, "PATH": f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}"}
    env.pop("COMMIT", None)
    return subprocess.run(["sh", str(SCRIPT), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def test_it_runs_the_protocols_cells_for_the_given_agents(tmp_path):
    store = tmp_path / "out" / "results.sqlite"
    done = _run("smoke", str(store), "muvfa-random", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (cell,) = proto.get_protocol("smoke").cells(agents=("muvfa-random",))
    with st.Store(store, create=False) as db:
        assert {t.meta["trial_id"] for t in db.trials()} == {
            proto.trial_id(cell, s) for s in cell.seeds}
    assert (tmp_path / "results" / "smoke" / "checkpoints").is_dir()


def test_bad_input_is_one_line_and_creates_nothing(tmp_path):
    store = tmp_path / "out" / "results.sqlite"
    for args, message in ((("nope", str(store)), "run_cells: unknown protocol 'nope'"),
                          (("smoke", str(store), "nobody"), "run_cells: unknown agent 'nobody'"),
                          ((), "usage: [COMMIT=1] sh tools/run_cells.sh")):
        done = _run(*args, cwd=tmp_path)
        assert done.returncode != 0 and done.stderr.strip().startswith(message), done.stderr
        assert done.stderr.strip().count("\n") == 0
    assert not (tmp_path / "out").exists()
