"""benchmarks/developmental.py at the smoke budget on the stand-in: the record and the Fig. 2
figure are written after every chunk from the runner's cell, and a rerun resumes that cell."""

import json

import numpy as np

from curious_bench.baselines import checkpoint


def test_crossings_first_epoch_at_or_above_each_threshold(benchmark_script):
    bench = benchmark_script("developmental")
    success = np.array([[0.2, 0.6, np.nan], [0.95, 0.5, np.nan], [0.5, 0.8, np.nan]])
    out = bench.crossings(success, np.array([10, 20, 30]))
    assert out["0.5"] == [20, 10, None] and out["0.9"] == [20, None, None]


def test_record_and_figure_every_chunk_then_resume(benchmark_script, tmp_path, capsys):
    bench = benchmark_script("developmental")
    out = tmp_path / "dev.json"
    args = ["--protocol", "smoke", "--task", "PointPush-Standin-v1", "--agent", "curious",
            "--chunk-epochs", "1", "--work-dir", str(tmp_path / "work"), "--out", str(out)]
    assert bench.main(args) == 0
    assert capsys.readouterr().out.count("env steps, success") == 2  # one line per chunk
    record = json.loads(out.read_text())
    n = len(record["modules"])
    assert record["epochs"] == [1, 2] and record["protocol"] == "smoke v1"
    for key in ("eval_success", "competence", "lp", "selector_probs"):
        assert np.asarray(record[key]).shape == (2, n), key
    assert len(record["first_reached"]["0.5"]) == n and "versions" in record
    assert out.with_suffix(".png").stat().st_size > 0
    # Resumed after its first chunk (the last checkpoint gone): one more chunk, the same record.
    directory = tmp_path / "work" / "checkpoints" / record["cell_id"]
    checkpoint.delete(directory, 2)
    out.unlink()
    assert bench.main(args) == 0
    assert capsys.readouterr().out.count("env steps, success") == 1
    resumed = json.loads(out.read_text())
    assert {k: v for k, v in resumed.items() if k != "wall_s"} == \
        {k: v for k, v in record.items() if k != "wall_s"}
    out.unlink()  # the cell is done: nothing is trained, and its record is written again
    assert bench.main(args) == 0
    assert capsys.readouterr().out.count("env steps, success") == 1
    assert json.loads(out.read_text())["eval_success"] == record["eval_success"]
