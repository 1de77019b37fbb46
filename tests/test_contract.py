"""The env contract (`tasks.contract`): every task family conforms under jit, and the check can
fail (an env that breaks one rule is caught, by name)."""

import jax
import jax.numpy as jnp
import pytest

from curious_bench import tasks
from curious_bench.tasks import contract


@pytest.mark.parametrize("task_id", tasks.registry.STANDIN_IDS)
def test_the_standins_conform(task_id):
    contract.check(tasks.make(task_id))


def test_the_fetch_task_conforms(paper_env):
    # cubes, distractors and every module kind (4M2D, the env the render tests share)
    contract.check(paper_env, n_steps=paper_env.config.episode_length)


def test_every_registered_id_has_the_contract_sizes():
    for task_id in tasks.list_tasks():
        config = tasks.task_config(task_id)
        assert len(config.module_names) == len(config.modules), task_id
        assert config.episode_length > 0 and config.observation_size > 0, task_id


class _Terminating:
    """The stand-in, but it sets done: the contract says episodes only truncate."""

    def __init__(self, env):
        self._env = env

    def __getattr__(self, name):
        return getattr(self._env, name)

    def step(self, state, action):
        return self._env.step(state, action).replace(done=jnp.ones(()))


class _WrongReward(_Terminating):
    def step(self, state, action):
        out = self._env.step(state, action)
        return out.replace(reward=out.reward + 1.0)


@pytest.mark.parametrize("broken, message", [(_Terminating, "done is set"),
                                              (_WrongReward, "reward != compute_reward")])
def test_the_check_catches_a_broken_env(broken, message):
    env = broken(tasks.make(tasks.registry.STANDIN_ID))
    with pytest.raises(AssertionError, match=message):
        contract.check(env, n_steps=2)


def test_info_is_the_contract_s():
    env = tasks.make(tasks.registry.STANDIN_ID)
    state = env.reset(jax.random.PRNGKey(0), jnp.int32(0))
    assert sorted(state.info) == sorted(contract.INFO_KEYS)
