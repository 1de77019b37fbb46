"""benchmarks/learnability.py at a tiny size: the record is written every epoch, a rerun with
more epochs resumes from the checkpoint and extends it, and other arguments are refused."""

import json
import shutil

import numpy as np
import pytest

TINY = ["--module", "pickplace0", "--table-goal-p", "0.5", "--seeds", "2", "--n-envs", "2",
        "--cycles", "1", "--updates", "1", "--batch-size", "16", "--n-eval", "2",
        "--buffer-episodes", "8", "--lift-goals", "4"]



def test_record_every_epoch_and_resume(benchmark_script, tmp_path):
    bench = benchmark_script("learnability")
    out, work = tmp_path / "curve.json", tmp_path / "work"
    args = [*TINY, "--out", str(out), "--work-dir", str(work)]
    bench.main([*args, "--epochs", "2"])
    first = json.loads(out.read_text())
    assert first["env_steps"] == [100, 200] and len(first["success"][0]) == 2
    assert first["sample_updates"] == [16, 32]  # 1 update of 16 rows per epoch
    assert first["flops_per_sample_update"] > 0
    bench.main([*args, "--epochs", "3"])  # resumes: one more epoch, the first two untouched
    record = json.loads(out.read_text())
    assert record["env_steps"] == [100, 200, 300]
    assert record["success"][:2] == first["success"] and len(record["sessions"]) == 2
    assert record["identity"]["table_goal_p"] == 0.5 and "versions" in record
    lift = record["lift_probe"]  # one all-air probe per epoch, the resumed ones appended
    assert lift["epochs"][:2] == first["lift_probe"]["epochs"] and len(lift["epochs"]) == 3
    assert all(0 <= s <= 1 for e in lift["epochs"] for s in e["success_lifted"])
    with pytest.raises(SystemExit, match="other arguments"):
        bench.main([*args, "--epochs", "4", "--updates", "2"])
    with pytest.raises(SystemExit, match="other arguments"):  # another state shape, too
        bench.main([*args, "--epochs", "4", "--seeds", "3"])
    bench.main([*args, "--epochs", "3"])  # everything asked for is recorded: nothing runs
    assert json.loads(out.read_text()) == record
    shutil.rmtree(work)  # a record whose checkpoint is gone is refused, never overwritten
    with pytest.raises(SystemExit, match="no checkpoint to resume them from"):
        bench.main([*args, "--epochs", "4"])
    assert json.loads(out.read_text()) == record


def test_probe_record_counts_only_goals_above_the_success_radius(benchmark_script):
    bench = benchmark_script("learnability")
    heights = np.array([[0.01, 0.2, 0.3, 0.04], [0.06, 0.07, 0.0, 0.0]])
    success = np.array([[1.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0]])
    out = bench.probe_record(heights, success)
    assert out["lifted_goals"] == [2, 2]
    assert out["success_lifted"] == [0.5, 0.0]  # the on-table successes do not count
    assert out["success_all_air"] == [0.75, 0.5]


def test_original_options_enter_the_identity_and_the_task(benchmark_script):
    bench = benchmark_script("learnability")
    args = bench.parse(["--module", "push0", "--out", "x.json",
                        "--original", "relative_cube_velocity", "gripper_start_height"])
    assert bench.identity(args)["original"] == ["gripper_start_height", "relative_cube_velocity"]
    assert "original" not in bench.identity(bench.parse(["--out", "x.json"]))  # old records
    task = bench.task_for("push0", 0.0, args.original)
    assert task.gripper_start_height == 0.2 and task.relative_cube_velocity


def test_table_reads_each_record_at_one_epoch(benchmark_script, tmp_path):
    bench = benchmark_script("learnability")
    ours = {"identity": {"module": "push0", "seeds": 2}, "env_steps": [10, 20],
            "success": [[0.0, 0.1], [0.5, 0.3]]}
    row = {"identity": {"module": "push0", "seeds": 2, "original": ["grip_from_qpos"]},
           "env_steps": [10], "success": [[0.2, 0.2]]}
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for path, record in zip(paths, (ours, row)):
        path.write_text(json.dumps(record))
    lines = bench.table(paths, 2).splitlines()
    assert lines[2] == "| push0 | ours | 2 | 20 | 0.50 / 0.30 | 0.40 | - |"
    assert "original grip_from_qpos" in lines[3] and "epoch 1 of 2 so far" in lines[3]


def test_learner_knobs_enter_the_identity_only_off_their_defaults(benchmark_script):
    bench = benchmark_script("learnability")
    default = bench.parse(["--out", "x.json"])
    assert not {"hidden", "actor_lr", "critic_lr", "polyak"} & set(bench.identity(default))
    args = bench.parse(["--out", "x.json", "--hidden", "128", "128", "--critic-lr", "3e-4"])
    ident = bench.identity(args)
    assert ident["hidden"] == [128, 128] and ident["critic_lr"] == 3e-4
    assert "actor_lr" not in ident
    hp = bench.agent_for(args).ddpg
    assert hp.hidden == (128, 128) and hp.critic_lr == 3e-4 and hp.actor_lr == 1e-3
    for bad in (["--hidden", "0"], ["--polyak", "1"], ["--stop-at", "0"]):
        with pytest.raises(SystemExit):
            bench.parse(["--out", "x.json", *bad])


def test_stop_at_needs_two_epochs_in_a_row(benchmark_script):
    bench = benchmark_script("learnability")
    record = {"success": [[0.95, 0.9], [0.8, 0.9], [0.9, 0.95]]}
    assert not bench.reached(record, 0.9)  # 0.85 then 0.925: one epoch only
    record["success"].append([1.0, 0.9])
    assert bench.reached(record, 0.9) and not bench.reached(record, None)
    assert not bench.reached({"success": [[1.0, 1.0]]}, 0.9)


def test_study_table_gives_first_crossings_per_seed_and_censors_the_rest(benchmark_script,
                                                                        tmp_path):
    bench = benchmark_script("learnability")
    record = {"identity": {"module": "push0", "n_envs": 8, "updates": 40, "batch_size": 256,
                           "hidden": [128, 128, 128]},
              "device": "cpu", "flops_per_sample_update": 1.0e6,
              "env_steps": [1000, 2000, 3000], "sample_updates": [10_000, 20_000, 30_000],
              "wall_s": [10.0, 20.0, 30.0],
              "success": [[0.1, 0.6], [0.5, 0.95], [0.7, 0.9]]}
    path = tmp_path / "w128.json"
    path.write_text(json.dumps(record))
    lines = bench.study_table([path]).splitlines()
    seed0, seed1, mean = lines[-3:]
    assert seed0.startswith("| 3 x 128, batch 256, 25.6 su/step (w128) | 1.00 | 0 |")
    assert "| 2e+04 / 2k / 20 | >3e+04 / >3k / >30 |" in seed0  # 0.5 at epoch 2; never 0.9
    assert "| 1e+04 / 1k / 10 | 2e+04 / 2k / 20 |" in seed1
    assert "| 2e+04 / 2k / 20 | >3e+04 / >3k / >30 | 3e+04 / 3k / 30, 0.80 |" in mean
