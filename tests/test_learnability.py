"""benchmarks/learnability.py at a tiny size: the record is written every epoch, a rerun with
more epochs resumes from the checkpoint and extends it, and other arguments are refused."""

import importlib.util
import json
import pathlib

import pytest

SCRIPT = pathlib.Path(__file__).parents[1] / "benchmarks" / "learnability.py"
TINY = ["--module", "pickplace0", "--table-goal-p", "0.5", "--seeds", "2", "--n-envs", "2",
        "--cycles", "1", "--updates", "1", "--batch-size", "16", "--n-eval", "2",
        "--buffer-episodes", "8"]


def _load():
    spec = importlib.util.spec_from_file_location("learnability", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_record_every_epoch_and_resume(tmp_path):
    bench = _load()
    out, work = tmp_path / "curve.json", tmp_path / "work"
    args = [*TINY, "--out", str(out), "--work-dir", str(work)]
    bench.main([*args, "--epochs", "2"])
    first = json.loads(out.read_text())
    assert first["env_steps"] == [100, 200] and len(first["success"][0]) == 2
    bench.main([*args, "--epochs", "3"])  # resumes: one more epoch, the first two untouched
    record = json.loads(out.read_text())
    assert record["env_steps"] == [100, 200, 300]
    assert record["success"][:2] == first["success"] and len(record["sessions"]) == 2
    assert record["identity"]["table_goal_p"] == 0.5 and "versions" in record
    with pytest.raises(SystemExit, match="other arguments"):
        bench.main([*args, "--epochs", "4", "--updates", "2"])
    with pytest.raises(SystemExit, match="other arguments"):  # another state shape, too
        bench.main([*args, "--epochs", "4", "--seeds", "3"])
