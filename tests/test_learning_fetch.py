"""The shared learner on the real MJX task: Reach-only (ModularFetch-1A-v2) is learned within a
few CPU minutes. One compile of the whole training program (about a minute here) and about a
minute of training for three vmapped seeds."""

import jax
import numpy as np

from curious_bench import tasks
from curious_bench.baselines import agents
from curious_bench.baselines import train as tr

# 12 epochs x 10 cycles x 2 episodes = 12 000 env steps and 2 400 updates per seed.
REACH_BUDGET = tr.TrainConfig(n_envs=2, n_epochs=12, cycles_per_epoch=10, n_updates=20,
                              batch_size=128, buffer_episodes=1000, n_eval=20)


def test_reach_is_learned_on_the_mjx_task():
    env = tasks.make("ModularFetch-1A-v2")
    trainer = tr.make_train(env, REACH_BUDGET, agents.get("muvfa-random"))
    _, records = jax.block_until_ready(
        jax.jit(jax.vmap(trainer))(jax.random.split(jax.random.key(7), 3)))
    success = np.asarray(records["eval_success_mean"])  # (seeds, epochs), 20 episodes each
    assert np.all(success[:, 0] <= 0.2), success  # it starts unable to reach
    # Measured at commit time: last-3-epoch means 0.98, 1.00, 0.97 (60 episodes per seed).
    assert success[:, -3:].mean() >= 0.9, success
    assert np.all(success[:, -3:].mean(1) >= 0.8), success
