"""benchmarks/learner_peak.py at a tiny size: every ratio is computed from its two timings and
the FLOP counts are the shapes' (matmul) and XLA's (update)."""

import json


def test_layer_shapes_are_the_actor_and_critic_denses(benchmark_script):
    shapes = benchmark_script("learner_peak").layer_shapes(10, 4, (256, 256, 256))
    assert shapes == [(10, 256), (256, 256), (256, 256), (256, 4),
                      (14, 256), (256, 256), (256, 256), (256, 1)]


def test_tiny_run_writes_consistent_ratios(benchmark_script, tmp_path):
    # The stand-in has no MuJoCo model, so the physics part is skipped (it runs on Fetch ids)
    out = tmp_path / "peak.json"
    assert benchmark_script("learner_peak").main(["--task", "PointPush-Standin-v1", "--batch",
                                                  "64", "--repeats", "2", "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    m, lr = r["matmul"], r["learner"]
    assert "physics" not in r
    assert m["flops"] == sum(6 * 64 * a * b for a, b in lr["layer_shapes"])
    assert lr["flops"] > m["flops"] / 3  # the update does at least every layer's forward pass
    assert abs(r["learner_share_of_matmul"] - lr["flops_per_s"] / m["flops_per_s"]) < 1e-9
    assert r["device"] and r["versions"]
