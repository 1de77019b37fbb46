"""benchmarks/gpu_check.py at a tiny size on the CPU (the stand-in task): it runs end to end
and writes every field of its record, so the GPU run, when a GPU is lent, is one command."""

import json

import pytest

pytestmark = pytest.mark.slow  # the whole script at a tiny size: a minute of compile


def test_gpu_check_tiny_writes_its_record(benchmark_script, tmp_path):
    module = benchmark_script("gpu_check")
    out = tmp_path / "gpu_check.json"
    assert module.main(["--tiny", "--task", "PointPush-Standin-v1", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert [r["batch"] for r in record["env"]] == [8]
    assert all(r["env_steps_per_s"] > 0 and r["compile_s"] > 0 for r in record["env"])
    assert [r["seeds"] for r in record["train"]] == [2]
    for r in record["train"]:
        assert r["env_steps_per_s"] > 0 and r["paper_cell_hours"] > 0
        assert set(r["part_s"]) == {"physics", "updates", "eval"}
    assert record["peak_memory_bytes"] > 0 and record["devices"] and record["versions"]
    # 316 epochs of 25 cycles from a measured 1-cycle epoch: the projection scales the cycles.
    one = record["train"][0]
    cycles_s = one["epoch_s"] - one["part_s"]["eval"]
    assert one["paper_cell_hours"] >= cycles_s * 25 * 316 / 3600 * 0.99
