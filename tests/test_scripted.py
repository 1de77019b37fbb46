"""The physics can do every achievable module: a scripted controller solves each from random
starts, on each physics backend (MJX and MuJoCo's C engine), holds a lifted cube between its
fingers, and never solves a distractor module."""

import jax
import numpy as np
import pytest

from curious_bench import tasks
from curious_bench.tasks import scripted
from curious_bench.tasks.modules import Kind

pytestmark = pytest.mark.slow  # minutes of compile and training: `-m "not slow"` skips it

EPISODES = 32


@pytest.fixture(scope="module", params=["mjx", "c"])
def backend_env(request, paper_env):
    return paper_env if request.param == "mjx" else tasks.make(paper_env.config, request.param)


@pytest.fixture(scope="module")
def scripted_rollouts(backend_env):
    env = backend_env
    run = jax.jit(jax.vmap(lambda rng, m: scripted.scripted_episode(env, rng, m),
                           in_axes=(0, None)))
    keys = jax.random.split(jax.random.PRNGKey(7), EPISODES)
    return {m: jax.device_get(run(keys, m)) for m in range(env.num_modules)}


@pytest.mark.parametrize("name", ["reach", "push0", "pickplace0", "stack0on1"])
def test_scripted_controller_solves_module(backend_env, scripted_rollouts, name):
    module = backend_env.config.module_names.index(name)
    success, _ = scripted_rollouts[module]
    assert success.mean() >= 0.9, f"{name}: final-step success {success.mean():.2f}"


def test_lifted_cube_stays_between_fingers(backend_env, scripted_rollouts, request):
    if backend_env.backend == "c":  # a known difference, kept visible: strict, so a fix shows
        request.applymarker(pytest.mark.xfail(strict=True, reason=(
            "on MuJoCo's C engine a lifted cube slips out of the grasp in about 5 % of scripted "
            "carries at the -v2 physics (7 of 128, leaderboard/benchmarks/"
            "scripted_settings.jsonl); MJX holds it")))
    paper_env = backend_env
    module = paper_env.config.module_names.index("pickplace0")
    _, (cube, grip, fingers) = scripted_rollouts[module]
    lifted = cube[..., 2] > paper_env.modules.goal_low[module, 2] + 0.02
    assert lifted.sum() > 100, "the controller should lift the cube in many steps"
    left = np.asarray(scripted.left_the_grasp(paper_env, module, cube, grip, fingers))
    assert not left.any(), f"a lifted cube left the grasp in {left.any(axis=1).sum()} episode(s)"


def test_scripted_controller_never_solves_distractors(backend_env, scripted_rollouts):
    kinds = np.asarray(backend_env.modules.kind)
    distractors = np.where(kinds == Kind.DISTRACT)[0]
    assert len(distractors) == 2
    for m in distractors:
        success, _ = scripted_rollouts[int(m)]
        assert success.sum() == 0
