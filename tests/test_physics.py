"""The physics seam (`tasks.physics`): the C backend (MuJoCo's C engine through `mujoco.batch`,
called from jitted code) conforms to the env contract, agrees with MJX until contact chaos sets
in, is bitwise repeatable at any thread count and across host devices, and turns an unstable
simulation into NaN (a diverged trial) instead of MuJoCo's silent reset."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from curious_bench import protocol as proto
from curious_bench import tasks
from curious_bench.core.errors import UserError
from curious_bench.tasks import contract, physics

TASK = "ModularFetch-R2P4D-v2"


def _rollout(env, n_envs: int, n_steps: int, seed: int = 0):
    """(reset obs, per-step obs, final physics state) of `n_envs` envs under random actions."""
    keys = jax.random.split(jax.random.key(seed), n_envs)
    actions = jax.random.uniform(jax.random.key(seed + 1), (n_steps, n_envs, 4), minval=-1,
                                 maxval=1)

    @jax.jit
    def run(keys, actions):
        first = jax.vmap(env.reset)(keys)
        last, obs = jax.lax.scan(lambda s, a: (lambda n: (n, n.obs))(jax.vmap(env.step)(s, a)),
                                 first, actions)
        return first.obs, obs, last.pipeline_state

    return jax.device_get(run(keys, actions))


def test_the_c_backend_conforms(paper_env):
    env = tasks.make(paper_env.config, "c")
    assert env.backend == "c" and env.config.backend == "c" and paper_env.backend == "mjx"
    contract.check(env, n_steps=env.config.episode_length)


@pytest.mark.slow
def test_the_backends_agree_until_contact():
    """Same reset states, same actions: the observations agree to float32 rounding for the
    first two control steps in every env (contact chaos parts them later, env by env: the
    horizon is measured by benchmarks/physics_backends.py)."""
    c, m = (_rollout(tasks.make("ModularFetch-Push0-v2", b), 16, 2) for b in ("c", "mjx"))
    np.testing.assert_allclose(c[0], m[0], atol=1e-6)
    np.testing.assert_allclose(c[1], m[1], atol=1e-5)


def test_c_is_bitwise_across_repeats_and_thread_counts(monkeypatch):
    runs = []
    for threads in ("1", "2", "2"):
        monkeypatch.setenv(physics.THREADS_ENV, threads)
        runs.append(_rollout(tasks.make(TASK, "c"), 8, 10))
    for other in runs[1:]:
        for a, b in zip(jax.tree.leaves(runs[0]), jax.tree.leaves(other)):
            np.testing.assert_array_equal(a, b)


def test_an_unstable_simulation_comes_back_as_nan():
    """MuJoCo resets a simulation it finds unstable and only warns; the backend reports NaN
    instead, so training stores the trial as diverged (tests/test_divergence.py)."""
    env = tasks.make(TASK, "c")
    state = jax.jit(env.reset)(jax.random.key(0))
    rows = np.array(state.pipeline_state.rows).view(np.float64)
    rows[1 + env.mj_model.nq + 7] = 1e12  # cube 0's vertical velocity
    bad = state.replace(pipeline_state=state.pipeline_state.replace(
        rows=jnp.asarray(rows.view(np.uint32))))
    nxt = jax.jit(env.step)(bad, jnp.zeros(4))
    assert np.isnan(np.asarray(nxt.obs)).any()
    assert np.isnan(np.asarray(nxt.pipeline_state.rows).view(np.float64)).all()
    fine = jax.jit(env.step)(state, jnp.zeros(4))
    assert np.isfinite(np.asarray(fine.obs)).all()


def test_c_over_two_host_devices_is_bitwise_the_one_device_run():
    """Envs sharded over two XLA CPU devices (each device's calls on its own thread, each with
    its own `Batch`) step exactly as on one device (a subprocess: the device count is fixed
    when JAX starts)."""
    script = textwrap.dedent(f"""
        import jax, numpy as np
        from curious_bench import tasks
        env = tasks.make({TASK!r}, "c")
        keys = jax.random.split(jax.random.key(0), 8)
        acts = jax.random.uniform(jax.random.key(1), (10, 8, 4), minval=-1, maxval=1)
        def run(keys, acts):
            s = jax.vmap(env.reset)(keys)
            return jax.lax.scan(lambda s, a: (jax.vmap(env.step)(s, a), None), s, acts)[0].obs
        one = np.asarray(jax.jit(run)(keys, acts))
        two = jax.pmap(run, in_axes=(0, 1))(keys.reshape(2, 4), acts.reshape(10, 2, 4, 4))
        assert len(jax.devices()) == 2
        np.testing.assert_array_equal(one, np.asarray(two).reshape(8, -1))
        print("ok")
    """)
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_the_backend_is_in_the_trial_identity_and_mjx_ids_stay():
    develop = proto.get_protocol("develop", 1)  # on MJX
    mjx_cell, = develop.cells(agents=("curious",), seeds=(0, 1, 2, 3))
    c_cell, = develop.cells(agents=("curious",), seeds=(0, 1, 2, 3), backend="c")
    same, = develop.cells(agents=("curious",), seeds=(0, 1, 2, 3), backend="mjx")
    assert proto.trial_id(same, 0) == proto.trial_id(mjx_cell, 0)
    assert proto.trial_id(c_cell, 0) != proto.trial_id(mjx_cell, 0)
    assert "backend" not in proto.resolved_config(mjx_cell)["task"]["config"]
    config = proto.resolved_config(c_cell)
    assert config["task"]["config"]["backend"] == "c" and proto.backend_of(config) == "c"
    assert proto.backend_of(proto.resolved_config(mjx_cell)) == "mjx"
    assert c_cell.make_env().backend == "c"


@pytest.mark.parametrize("task, backend, message", [
    (TASK, "warp", "unknown physics backend 'warp'"),
    (proto.STANDIN_TASK, "c", "the pure-JAX stand-in has no MuJoCo physics")])
def test_a_bad_backend_is_one_clear_error(task, backend, message):
    with pytest.raises(UserError, match=message):
        tasks.make(task, backend)
