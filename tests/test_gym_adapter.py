"""The Gymnasium goal-env adapter: API conformance, HER-style reward relabelling, module choice."""

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from curious_bench.tasks.gym_adapter import GymGoalEnv

TASK = "ModularFetch-4M2D-v2"
REACH, STACK = 0, 3


@pytest.fixture(scope="module")
def gym_env():
    env = GymGoalEnv(TASK)  # compiles reset and step once; other adapters of TASK share them
    yield env
    env.close()


def test_spaces(gym_env):
    n = gym_env.num_modules
    assert n == 6  # reach, push0, pickplace0, stack0on1, distract0, distract1
    space = gym_env.observation_space
    assert space["observation"].shape == (gym_env.env.observation_size + n,)
    assert space["achieved_goal"].shape == space["desired_goal"].shape == (3,)
    assert gym_env.action_space.shape == (4,)
    assert gym_env.metadata["render_fps"] == 25


def test_check_env(gym_env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym_env, skip_render_check=True)
    # The checker's warnings are "WARN: ..."; only the (deliberate) unbounded Box may warn.
    complaints = [str(w.message) for w in caught
                  if "WARN:" in str(w.message) and "infinity" not in str(w.message)]
    assert not complaints, complaints


def _reach_action(obs, info):
    """A P-controller on the grip site: Reach succeeds within a few steps."""
    return np.append(np.clip((obs["desired_goal"] - info["gripper"]) / 0.05, -1, 1), 1.0)


def test_compute_reward_matches_step_rewards(gym_env):
    rng = np.random.default_rng(0)
    transitions = []  # (achieved, desired, info, reward)
    # A whole Reach episode (successes and failures, truncation at the time limit), then Stack.
    obs, info = gym_env.reset(seed=1, options={"module": REACH})
    truncs = []
    for _ in range(gym_env.config.episode_length):
        obs, reward, terminated, truncated, info = gym_env.step(_reach_action(obs, info))
        assert terminated is False
        truncs.append(truncated)
        transitions.append((obs["achieved_goal"], obs["desired_goal"], info, reward))
    assert truncs == [False] * (len(truncs) - 1) + [True]
    obs, info = gym_env.reset(seed=2, options={"module": STACK})
    for _ in range(8):
        obs, reward, _, _, info = gym_env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        transitions.append((obs["achieved_goal"], obs["desired_goal"], info, reward))

    achieved, desired, infos, rewards = map(list, zip(*transitions))
    rewards = np.array(rewards, np.float32)
    assert {0.0, -1.0} <= set(rewards.tolist())  # both outcomes are exercised
    assert all(i["is_success"] == (r == 0.0) for i, r in zip(infos, rewards))
    info_array = np.empty(len(infos), object)
    info_array[:] = infos  # what SB3's HER replay buffer passes
    for batch_info in (info_array, infos):
        out = gym_env.compute_reward(np.stack(achieved), np.stack(desired), batch_info)
        assert out.dtype == np.float32 and out.shape == rewards.shape
        np.testing.assert_array_equal(out, rewards)
    # One transition at a time, as GoalEnv's docstring asserts; and a (2, B) batch.
    for a, d, i, r in transitions[:5]:
        assert gym_env.compute_reward(a, d, i) == r
    two = gym_env.compute_reward(np.stack([achieved] * 2), np.stack([desired] * 2),
                                 np.stack([info_array] * 2))
    np.testing.assert_array_equal(two, np.stack([rewards] * 2))

    # Relabelling: achieved as the goal succeeds, except Stack with the gripper at the goal.
    goal = np.stack(achieved)
    relabelled = gym_env.compute_reward(goal, goal, info_array)
    is_stack = np.array([i["module"] == STACK for i in infos])
    np.testing.assert_array_equal(relabelled[~is_stack], 0.0)
    g = np.array([0.0, 0.0, 0.45], np.float32)
    assert gym_env.compute_reward(g, g, {"module": STACK, "gripper": g}) == -1.0
    assert gym_env.compute_reward(g, g, {"module": STACK, "gripper": g + [0, 0, 0.2]}) == 0.0


def test_module_option(gym_env):
    n = gym_env.num_modules
    for m in range(n):
        obs, info = gym_env.reset(seed=m, options={"module": m})
        assert info["module"] == m
        np.testing.assert_array_equal(obs["observation"][-n:], np.eye(n)[m])
        obs, _, _, _, info = gym_env.step(np.zeros(4, np.float32))
        assert info["module"] == m
        np.testing.assert_array_equal(obs["observation"][-n:], np.eye(n)[m])
    with pytest.raises(ValueError, match="module must be in"):
        gym_env.reset(options={"module": n})
    # Without options the module is drawn from np_random: seeded, reproducible, all of them.
    drawn = [gym_env.reset(seed=s)[1]["module"] for s in range(40)]
    assert set(drawn) == set(range(n))
    assert drawn == [gym_env.reset(seed=s)[1]["module"] for s in range(40)]


def test_fixed_module_shares_compiled_functions(gym_env):
    env = GymGoalEnv(TASK, module=2)
    assert env._step_fn is gym_env._step_fn  # same config: no second compile
    assert {env.reset(seed=s)[1]["module"] for s in range(5)} == {2}
    assert env.reset(seed=0, options={"module": 1})[1]["module"] == 1


def test_render_rgb_array(gym_env):
    env = GymGoalEnv(TASK, render_mode="rgb_array", width=160, height=120)
    assert env.render() is None  # nothing to draw before reset
    env.reset(seed=0, options={"module": REACH})
    frame = env.render()
    env.close()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 10


# ---- exactly what Stable-Baselines3's HerReplayBuffer passes (copy_info_dict=False) ----------

def _episode(env, module, steps=12, seed=3):
    """(achieved, desired, infos, rewards) of one episode of `module` with random actions."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    rows = []
    for _ in range(steps):
        obs, reward, _, _, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        rows.append((obs["achieved_goal"], obs["desired_goal"], info, reward))
    achieved, desired, infos, rewards = map(list, zip(*rows))
    return np.stack(achieved), np.stack(desired), infos, np.array(rewards, np.float32)


@pytest.mark.parametrize("module", [REACH, 1, 2, STACK])  # reach, push0, pickplace0, stack0on1
def test_fixed_module_needs_no_infos_as_sb3_passes_them(gym_env, module):
    env = GymGoalEnv(TASK, module=module)
    achieved, desired, infos, rewards = _episode(env, module)
    empty = np.array([{} for _ in infos], object)  # SB3: a list of empty dicts per batch row
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, empty), rewards)
    # HER relabelling: SB3 puts future achieved goals in place of the desired ones.
    future = np.roll(achieved, -1, axis=0)
    relabelled = env.compute_reward(achieved, future, empty)
    copied = np.array(infos, object)  # copy_info_dict=True gives the same answer
    np.testing.assert_array_equal(env.compute_reward(achieved, future, copied), relabelled)
    if module == STACK:  # 6-D: [cube, grip] / [goal, goal]; clearance from the achieved grip
        assert env.observation_space["achieved_goal"].shape == (6,)
        g = np.array([0.0, 0.0, 0.45], np.float32)
        near, far = np.r_[g, g], np.r_[g, g + [0, 0, 0.2]]
        assert env.compute_reward(near, np.r_[g, g], [{}]) == -1.0
        assert env.compute_reward(far, np.r_[g, g], [{}]) == 0.0
        with pytest.raises(ValueError, match="fixed to stack0on1"):
            env.reset(options={"module": REACH})


def test_drawn_module_with_empty_infos_says_what_to_set(gym_env):
    achieved, desired, _, _ = _episode(gym_env, None)
    with pytest.raises(ValueError, match="copy_info_dict=True"):
        gym_env.compute_reward(achieved, desired, [{} for _ in achieved])


def test_one_module_task_is_a_fixed_module_for_sb3():
    """A one-module task has only one module to draw, so the adapter fixes it: SB3's default
    empty infos (copy_info_dict=False) relabel rewards as the env computed them."""
    from curious_bench.tasks import Kind, Module, TaskConfig

    env = GymGoalEnv(TaskConfig(n_cubes=1, modules=(Module(Kind.PUSH, 0),)))
    assert env.module == 0
    achieved, desired, infos, rewards = _episode(env, 0)
    empty = np.array([{} for _ in infos], object)  # what SB3's HerReplayBuffer passes
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, empty), rewards)
    # A relabelled goal the cube reached scores 0 (success), whatever the infos hold.
    np.testing.assert_array_equal(env.compute_reward(achieved, achieved, list(empty)),
                                  np.zeros(len(achieved), np.float32))
    env.close()
