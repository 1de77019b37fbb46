"""The Ray executor: a local head on 127.0.0.1 started inside the test run, the smoke scaling
study through it (same table as the local executor, finished cells never redone), a task that
fails once is retried, and the head is shut down. CI installs the `ray` extra: nothing skips."""

import dataclasses
import pathlib
import sys
import time

import pytest
import ray

from curious_bench import protocol as proto
from curious_bench import ray_executor, scaling
from curious_bench.baselines.agents import PLUGIN_ENV
from curious_bench.core.errors import UserError
from curious_bench.executors import LocalExecutor
from curious_bench.ray_executor import RayExecutor
from curious_bench.store import Store

# Workers cannot import this test module by name: ship its functions by value.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


pytestmark = pytest.mark.slow  # minutes of compile and training: `-m "not slow"` skips it

def _raise_first_time(marker: str, error: type[Exception], message: str) -> str:
    """Raises `error` on the first call for `marker` (leaving the file behind), returns on
    later ones."""
    path = pathlib.Path(marker)
    if not path.exists():
        path.write_text("failed once")
        raise error(message.format(name=path.name))
    return path.name


def fail_first_time(marker: str) -> str:
    """A transient failure: a RuntimeError on the first call only."""
    return _raise_first_time(marker, RuntimeError, "first attempt for {name} fails")


def bad_input_first_time(marker: str) -> str:
    """Like `fail_first_time`, with the `UserError` that bad input raises."""
    return _raise_first_time(marker, UserError, "bad input {name}")


def mark_after(marker_and_seconds: tuple[str, float]) -> str:
    """Leaves `<marker>.started`, sleeps, then leaves `marker` behind: a cell still running, or
    one already done (0 s)."""
    marker, seconds = marker_and_seconds
    pathlib.Path(marker + ".started").write_text("running")
    time.sleep(seconds)
    pathlib.Path(marker).write_text("ran to the end")
    return marker


@pytest.fixture(scope="module")
def executor():
    ex = RayExecutor("local", max_retries=1, num_cpus=1)
    yield ex
    ex.close()
    assert not ray.is_initialized()  # the head this test started is gone


def small_smoke_study() -> proto.Protocol:
    """The smoke study cut to 2 cells (Ray workers start slowly on 2 cores): 1 and 2 modules."""
    smoke = scaling.get_study("smoke")
    points = tuple(p for p in smoke.points if p.series == proto.ACHIEVABLE)
    return dataclasses.replace(smoke, points=points, agents=(proto.DEFAULT_BASELINE,))


def metrics(store: Store) -> list[tuple]:
    return store.con.execute("SELECT t.task, t.agent, t.seed, e.epoch, e.eval_success_json, "
                             "e.metrics_json FROM epochs e JOIN trials t USING (trial_id) "
                             "ORDER BY 1, 2, 3, 4").fetchall()


def test_head_listens_on_loopback_only(executor):
    assert ray.get_runtime_context().gcs_address.startswith("127.0.0.1:")
    assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}


def test_smoke_study_on_ray_gives_the_local_table(executor, tmp_path):
    study = small_smoke_study()
    with Store(tmp_path / "local.sqlite") as local, Store(tmp_path / "ray.sqlite") as remote:
        scaling.run(study, local, str(tmp_path / "work_local"), LocalExecutor())
        done = scaling.run(study, remote, str(tmp_path / "work_ray"), executor)
        assert len(done) == len(study.cells()) == 2
        local_rows, _ = scaling.tables(study, local)
        ray_rows, ray_cost = scaling.tables(study, remote)
        assert [r["n_modules"] for r in ray_rows] == [1, 2]
        assert scaling.results_markdown(study, ray_rows) == scaling.results_markdown(study,
                                                                                   local_rows)
        assert scaling.to_csv(ray_rows, scaling.RESULT_COLUMNS) == scaling.to_csv(
            local_rows, scaling.RESULT_COLUMNS)
        assert metrics(remote) == metrics(local) and len(metrics(local)) > 0
        assert len(ray_cost) == 2
        assert all(r["env_steps_per_s"] > 0 and r["compile_s"] > 0 for r in ray_cost)
        assert scaling.run(study, remote, str(tmp_path / "work_ray"), executor) == []
        paths = scaling.write_outputs(study, remote, tmp_path / "out")
        assert sorted(p.name for p in paths) == ["cost.csv", "cost.md", "cost.png",
                                                 "growth.csv", "results.csv", "results.md",
                                                 "results.png"]
        assert all(p.stat().st_size > 0 for p in paths)


def test_a_failed_task_is_retried(executor, tmp_path):
    markers = [str(tmp_path / f"m{i}") for i in range(2)]
    assert sorted(executor.map(fail_first_time, markers)) == ["m0", "m1"]
    no_retry = RayExecutor("local", max_retries=0)  # joins the running cluster
    with pytest.raises(RuntimeError, match="first attempt for m2 fails"):
        list(no_retry.map(fail_first_time, [str(tmp_path / "m2")]))


def test_an_interrupted_map_stops_the_worker_still_running(executor, tmp_path):
    """An interrupted run closes the map (runner.run_cells): a task still running is killed,
    not left to finish its cell on the cluster."""
    slow, fast = str(tmp_path / "slow"), str(tmp_path / "fast")
    arriving = executor.map(mark_after, [(slow, 8.0), (fast, 0.0)])
    assert next(arriving) == fast
    # Close once the slow task runs: a task Ray has pushed to a worker that has not started it
    # can still run after ray.cancel (a Ray race, ray-project/ray#24359), which a loaded
    # machine widens; this test is about the worker still running.
    started = pathlib.Path(slow + ".started")
    for _ in range(600):
        if started.exists():
            break
        time.sleep(0.1)
    assert started.exists()
    arriving.close()
    time.sleep(12)  # past the slow task's end, had it run on
    assert not pathlib.Path(slow).exists()


def test_bad_arguments_are_value_errors():
    with pytest.raises(ValueError, match="max_retries"):
        RayExecutor("local", max_retries=-1)
    with pytest.raises(ValueError, match="address"):
        RayExecutor("")


def test_a_user_error_is_not_retried(executor, tmp_path):
    # max_retries=1 would make a second attempt succeed: the error must come back from the first
    with pytest.raises(UserError, match="bad input u0"):
        list(executor.map(bad_input_first_time, [str(tmp_path / "u0")]))


def test_workers_get_the_cache_and_agent_module_variables(monkeypatch):
    monkeypatch.setenv(ray_executor.CACHE_ENV, "/cache")
    monkeypatch.setenv(PLUGIN_ENV, "my_agents")
    assert ray_executor.worker_env(0) == {ray_executor.CACHE_ENV: "/cache", PLUGIN_ENV: "my_agents"}
    assert ray_executor.worker_env(0.5)["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"


def test_a_callers_runtime_env_is_merged_not_replaced():
    caller = {"pip": ["x"], "env_vars": {"A": "caller", "B": "b"}}
    merged = ray_executor.merge_runtime_env(caller, {"A": "ours", "C": "c"})
    assert merged == {"pip": ["x"], "env_vars": {"A": "caller", "B": "b", "C": "c"}}
    assert caller == {"pip": ["x"], "env_vars": {"A": "caller", "B": "b"}}  # not modified
    assert ray_executor.merge_runtime_env(None, {}) == {}
    assert ray_executor.merge_runtime_env({"pip": ["x"]}, {"C": "c"}) == {
        "pip": ["x"], "env_vars": {"C": "c"}}


class FakeRef:
    def __init__(self, value=None, error=None, ready=True):
        self.value, self.error, self.ready = value, error, ready


class FakeRay:
    """`wait`/`get`/`cancel` over refs that are finished or not, as Ray orders them: the ready
    ones in input order."""

    def __init__(self):
        self.cancelled = []

    def wait(self, refs, num_returns=1, timeout=None):
        ready = [r for r in refs if r.ready][:num_returns]
        assert ready or timeout == 0, "the fake cannot block"
        return ready, [r for r in refs if r not in ready]

    def get(self, ref):
        if ref.error is not None:
            raise ref.error
        return ref.value

    def cancel(self, ref, force=False):
        assert force, "a running cell is stopped, not left to finish its chunk"
        self.cancelled.append(ref)


def test_results_that_finished_before_a_failure_are_yielded_before_it_is_raised():
    fake, got = FakeRay(), []
    slow = FakeRef("slow", ready=False)
    refs = [FakeRef(0), FakeRef(error=RuntimeError("boom")), FakeRef(1),
            FakeRef(error=RuntimeError("second")), slow, FakeRef(2)]
    with pytest.raises(RuntimeError, match="boom"):
        for value in ray_executor.as_completed(fake, refs):
            got.append(value)
    assert got == [0, 1, 2] and fake.cancelled == [slow]


def test_closing_the_results_early_cancels_the_tasks_still_running():
    """What an interrupted run does (runner.run_cells closes the map on its way out)."""
    fake = FakeRay()
    slow = [FakeRef("a", ready=False), FakeRef("b", ready=False)]
    arriving = ray_executor.as_completed(fake, [FakeRef(0), *slow])
    assert next(arriving) == 0
    arriving.close()
    assert fake.cancelled == slow


def test_a_returned_user_error_is_raised_after_the_finished_results():
    fake, got = FakeRay(), []
    refs = [FakeRef(ray_executor.NotRetried(UserError("bad"))), FakeRef(7)]
    with pytest.raises(UserError, match="bad"):
        for value in ray_executor.as_completed(fake, refs):
            got.append(value)
    assert got == [7] and fake.cancelled == []
