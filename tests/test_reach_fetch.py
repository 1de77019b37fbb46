"""Reach on the real MJX task, trained once through the runner (`reach_run`): the shared learner
learns it within a few CPU minutes, and `curious-bench render` turns a trial's checkpoint into a
video of its policy. Known answer: the restored policy reaches its goals, where an untrained
learner of the same agent, from the same starts, does not."""

import jax
import numpy as np
import pytest
from PIL import Image

from curious_bench import protocol, render_policy, runner
from curious_bench.baselines import agents, train
from curious_bench.core.errors import UserError
from curious_bench.store import Store
from curious_bench.tasks import render

pytestmark = pytest.mark.slow  # minutes of compile and training: `-m "not slow"` skips it

# 9 epochs x 10 cycles x 2 episodes = 9 000 env steps and 1 800 updates per seed: Reach alone on
# the MJX task is learned by then (below), and `render` reads its checkpoint.
REACH_TASK = "ModularFetch-1A-v2"


@pytest.fixture(scope="module")
def reach_run(tmp_path_factory):
    """One trained Fetch cell (muvfa-random on Reach, 3 vmapped seeds) through the runner:
    (store path, work dir, `runner.CellResult`)."""
    budget = train.TrainConfig(n_envs=2, n_epochs=9, cycles_per_epoch=10, n_updates=20,
                         batch_size=128, buffer_episodes=1000, n_eval=20)
    cell = protocol.CellSpec(REACH_TASK, "muvfa-random", (0, 1, 2), budget, "test-reach")
    root = tmp_path_factory.mktemp("reach")
    with Store(root / "results.sqlite") as store:
        (result,) = runner.run_cells([cell], store, root / "work")
    return root / "results.sqlite", root / "work", result


def test_reach_is_learned_on_the_mjx_task(reach_run):
    _, _, result = reach_run
    success = result.records["eval_success_mean"]  # (seeds, epochs), 20 episodes each
    assert np.all(success[:, 0] <= 0.2), success  # it starts unable to reach
    # Measured at commit time: mean 0.99 over the last 3 epochs of the 3 seeds (0.90 from the 4th).
    assert success[:, -3:].mean() >= 0.9, success
    assert np.all(success[:, -3:].mean(1) >= 0.8), success


ROLLOUT_SEEDS = tuple(range(8))


def _final_success(env, policy, seeds):
    """The active module's success at the last step of one episode per rollout seed."""
    T = env.config.episode_length
    return [float(render.rollout(env, policy, jax.random.PRNGKey(s), np.int32(0), T)
                  ["success"][-1]) for s in seeds]


def test_the_restored_policy_is_the_trained_one(reach_run):
    store, work, result = reach_run
    env, policy = render_policy.trial_policy(store, work, result.trial_ids[1])
    agent = agents.get(result.cell.agent_name)
    fresh = train.make_train(env, result.cell.train, agent).init(jax.random.PRNGKey(1)).learner
    fresh_policy = agent.learner_ops().make_policy(fresh)

    def untrained(s):
        return fresh_policy(s.obs, s.info["module"], s.info["goals"])

    trained = _final_success(env, policy, ROLLOUT_SEEDS)
    assert sum(trained) >= 6, trained  # of 8, at eval success ~0.99
    assert sum(_final_success(env, untrained, ROLLOUT_SEEDS)) <= 2


def test_render_writes_the_policy_episode(reach_run, tmp_path):
    store, work, result = reach_run
    ep = render_policy.render_trial(store, work, result.trial_ids[1], 0, tmp_path / "r.gif", 0)
    assert len(ep.qpos) == 51 and (ep.module == 0).all()
    with Image.open(tmp_path / "r.gif") as im:
        assert im.n_frames >= 2 and im.size == (render.DEFAULT_WIDTH, render.DEFAULT_HEIGHT)


def test_render_refuses_unknown_trials_and_modules(reach_run, tmp_path):
    store, work, result = reach_run
    with pytest.raises(UserError, match="no trial 'nope'"):
        render_policy.render_trial(store, work, "nope", 0, tmp_path / "x.gif")
    with pytest.raises(UserError, match=r"module must be in \[0, 1\), got 3"):
        render_policy.render_trial(store, work, result.trial_ids[0], 3, tmp_path / "x.gif")


def test_a_seed_whose_sibling_diverged_is_still_found(reach_run, tmp_path):
    # The cell id hashes every seed of the cell, a diverged one included.
    import shutil
    import sqlite3

    store, work, result = reach_run
    copy = tmp_path / "results.sqlite"
    shutil.copy(store, copy)
    con = sqlite3.connect(copy)
    con.execute("UPDATE trials SET status = 'failed', failed_epoch = 3 WHERE trial_id = ?",
                [result.trial_ids[0]])
    con.commit()
    con.close()
    cell, seed = render_policy.cell_of_trial(copy, result.trial_ids[1])
    assert cell.seeds == result.cell.seeds and seed == result.cell.seeds[1]
    with pytest.raises(UserError, match="diverged at epoch 3: no policy to render"):
        render_policy.cell_of_trial(copy, result.trial_ids[0])
