"""Checkpoints (`baselines.checkpoint`): resuming a vmapped two-seed run from a checkpoint in a
fresh Trainer continues it bitwise; bad checkpoints fail with clear errors."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
import pytest

from curious_bench.baselines import agents, checkpoint, ddpg
from curious_bench.baselines import train as tr
from curious_bench.tasks import standin

CONFIG = tr.TrainConfig(n_envs=2, n_epochs=4, cycles_per_epoch=2, n_updates=2, batch_size=16,
                        buffer_episodes=6, n_eval=4)  # the buffer wraps within the run
AGENT = dataclasses.replace(agents.get("muvfa-random"), name="muvfa-random-small",
                            actor_critic=ddpg.ActorCriticConfig(hidden=(16, 16)))
HALF = CONFIG.n_epochs // 2


def _bits(x):
    return np.asarray(jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key)
                      else x)


def _assert_bitwise_equal(a, b):
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(_bits(x), _bits(y))


def _programs(trainer):
    init = jax.jit(jax.vmap(trainer.init))
    run = jax.jit(jax.vmap(trainer.run, in_axes=(0, None)), static_argnums=1)
    return init, run


@pytest.fixture(scope="module")
def env():
    return standin.PointPushStandin()


@pytest.fixture(scope="module")
def seeds():
    return jax.random.split(jax.random.key(7), 2)


@pytest.mark.slow
def test_resume_from_checkpoint_is_bitwise_identical(env, seeds, tmp_path):
    init, run = _programs(tr.make_train(env, CONFIG, AGENT))
    whole_state, whole_records = run(init(seeds), CONFIG.n_epochs)

    half_state, first_records = run(init(seeds), HALF)
    step = checkpoint.save(tmp_path, half_state, {"trial": "t0", "epochs_done": HALF})
    assert step == HALF and checkpoint.latest_step(tmp_path) == HALF

    fresh_init, fresh_run = _programs(tr.make_train(env, CONFIG, AGENT))  # as a new process would
    like = fresh_init(jax.random.split(jax.random.key(0), 2))  # other keys: nothing leaks from it
    restored, meta = checkpoint.restore(tmp_path, like)
    assert meta == {"trial": "t0", "epochs_done": HALF}
    _assert_bitwise_equal(restored, half_state)
    assert restored.key.dtype == half_state.key.dtype  # typed PRNG keys come back typed
    resumed_state, second_records = fresh_run(restored, CONFIG.n_epochs - HALF)

    _assert_bitwise_equal(resumed_state, whole_state)  # params, optimisers, buffer, keys, ...
    joined = jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=1), first_records,
                          second_records)  # records: (seeds, epochs, ...)
    _assert_bitwise_equal(joined, whole_records)
    np.testing.assert_array_equal(whole_records["epoch"][0], np.arange(1, CONFIG.n_epochs + 1))
    assert not np.array_equal(_bits(whole_state.key[0]), _bits(whole_state.key[1]))


@pytest.fixture(scope="module")
def saved(env, seeds, tmp_path_factory):
    directory = tmp_path_factory.mktemp("ckpt")
    init, _ = _programs(tr.make_train(env, CONFIG, AGENT))
    state = init(seeds)
    checkpoint.save(directory, state, step=1)
    return directory, state


def test_a_restored_state_is_placed_as_the_like_state(saved):
    """Committed like orbax's arrays, a resumed run would lower with shardings and compile a
    program of its own instead of the fresh run's (a persistent-cache miss)."""
    directory, state = saved
    for like in (state, jax.device_put(state, jax.devices()[0])):  # uncommitted, committed
        restored, _ = checkpoint.restore(directory, like)
        for got, want in zip(jax.tree.leaves(restored), jax.tree.leaves(like)):
            assert (got.committed, got.sharding) == (want.committed, want.sharding)


def test_structure_mismatch_is_a_clear_error(env, saved):
    directory, state = saved
    one_seed = tr.make_train(env, CONFIG, AGENT).init(jax.random.key(0))  # no seed axis
    with pytest.raises(checkpoint.CheckpointError, match="does not match.*saved shape/dtype"):
        checkpoint.restore(directory, one_seed)
    flat_agent = dataclasses.replace(AGENT, goal_layout="flat",  # narrower network input
                                     interest_replay=False)
    flat = jax.vmap(tr.make_train(env, CONFIG, flat_agent).init)(jax.random.split(
        jax.random.key(0), 2))
    with pytest.raises(checkpoint.CheckpointError, match="Dense_0/kernel"):
        checkpoint.restore(directory, flat)
    with pytest.raises(checkpoint.CheckpointError, match="missing|unexpected"):
        checkpoint.restore(directory, {"something": jnp.zeros(3)})


def test_missing_checkpoints_are_clear_errors(saved, tmp_path):
    directory, state = saved
    assert checkpoint.latest_step(tmp_path / "none") is None
    with pytest.raises(checkpoint.CheckpointError, match="no checkpoint in"):
        checkpoint.restore(tmp_path / "none", state)
    with pytest.raises(checkpoint.CheckpointError, match=r"no checkpoint step 5 .*\[1\]"):
        checkpoint.restore(directory, state, step=5)


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    state = {"x": jnp.arange(4.0)}
    checkpoint.save(tmp_path, state, step=1)
    for path in (tmp_path / "1" / "state").rglob("*"):
        if path.is_file():
            path.write_bytes(b"garbage")
    with pytest.raises(checkpoint.CheckpointError, match="unreadable"):
        checkpoint.restore(tmp_path, state)


def test_keeps_the_newest_k_checkpoints(tmp_path):
    for step in range(1, 5):
        checkpoint.save(tmp_path, {"x": jnp.full(3, float(step))}, step=step, keep=2)
    assert checkpoint.all_steps(tmp_path) == [3, 4]
    restored, _ = checkpoint.restore(tmp_path, {"x": jnp.zeros(3)})
    np.testing.assert_array_equal(restored["x"], 4.0)


def test_a_crash_mid_save_leaves_the_previous_latest(tmp_path, monkeypatch):
    checkpoint.save(tmp_path, {"x": jnp.ones(3)}, step=1)

    async def crash(*args, **kwargs):  # the state item is written, the JSON item never is
        raise RuntimeError("simulated crash")

    monkeypatch.setattr(ocp.JsonCheckpointHandler, "async_save", crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        checkpoint.save(tmp_path, {"x": jnp.full(3, 2.0)}, step=2)
    monkeypatch.undo()
    assert checkpoint.latest_step(tmp_path) == 1
    restored, _ = checkpoint.restore(tmp_path, {"x": jnp.zeros(3)})
    np.testing.assert_array_equal(restored["x"], 1.0)
    checkpoint.save(tmp_path, {"x": jnp.full(3, 3.0)}, step=2)  # the step can be saved again
    assert checkpoint.latest_step(tmp_path) == 2
