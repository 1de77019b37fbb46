"""The env contract: what a modular goal env gives the agents, written down once.

Every task env (`ModularFetchArm`, the stand-in `PointPushStandin`, a task of your own) is a
`ModularGoalEnv`: pure `reset(rng, module)` / `step(state, action)` whose state carries `obs`,
`reward`, `done` (always 0: episodes only truncate), `metrics["success"]` and an `info` dict that
`initial_info` builds and `advance_info` advances (one implementation for all envs):

  module       () int32   the module this episode practises
  goals        (N, 3)     every module's goal (a Stack goal follows its base cube)
  outcomes     (N, 3)     every module's achieved outcome now; outcomes0 at reset
  moved        (N,) bool  whether each outcome has moved since reset (interest replay's buffers)
  gripper      (3,)       the grip position (Stack's reward needs its clearance)
  distractors  (D, 3)     the distractor cubes (they random-walk, out of reach)
  steps        () int32   steps taken; truncation () float: 1 at the time limit
  rng          key        the distractors' random walk

and `reward = compute_reward(module, outcomes[module], goals[module], gripper)[0]` at every step.
`check(env)` verifies all of it for one env under jit (tests run it on every task family).
"""

from __future__ import annotations

from typing import Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from curious_bench.core.goals import GOAL_SIZE

from . import distractors as dist
from . import modules as mod

INFO_KEYS = ("module", "goals", "outcomes", "outcomes0", "moved", "gripper", "distractors",
             "steps", "truncation", "rng")


class ModularGoalEnv(Protocol):
    """The interface the training loop, the replay and the adapters rely on."""

    modules: mod.ModuleArrays
    config: Any  # has episode_length, modules (the Module tuple), module_names
    renderable: bool  # a MuJoCo scene that `tasks.render` can draw (not the stand-in)

    @property
    def num_modules(self) -> int: ...

    @property
    def observation_size(self) -> int: ...

    @property
    def action_size(self) -> int: ...

    def reset(self, rng: jax.Array, module: jax.Array | None = None) -> Any: ...

    def step(self, state: Any, action: jax.Array) -> Any: ...

    def compute_reward(self, module, achieved, goal, gripper) -> tuple[jax.Array, jax.Array]: ...

    def sensor_offset(self, module: int, offset) -> np.ndarray: ...


def initial_info(modules: mod.ModuleArrays, module, goals: jax.Array, entities: jax.Array,
                 distractors: jax.Array, walk_rng: jax.Array) -> dict:
    """The info of a fresh episode: `goals` as sampled (tracked onto `entities` here),
    `entities` the entity table (row 0 the grip, then cubes, then distractors)."""
    outs = mod.outcomes(modules, entities)
    return dict(module=jnp.asarray(module, jnp.int32),
                goals=mod.track_goals(modules, goals, entities), outcomes=outs, outcomes0=outs,
                moved=jnp.zeros(outs.shape[0], bool), gripper=entities[0],
                distractors=distractors, steps=jnp.zeros((), jnp.int32),
                truncation=jnp.zeros(()), rng=walk_rng)


def walk_distractors(info: dict, sigma: float) -> tuple[jax.Array, jax.Array]:
    """(the info's next rng, the distractors after one random-walk step)."""
    rng, walk_rng = jax.random.split(info["rng"])
    return rng, dist.walk(walk_rng, info["distractors"], sigma)


def advance_info(modules: mod.ModuleArrays, info: dict, entities: jax.Array,
                 distractors: jax.Array, rng: jax.Array, episode_length: int) -> dict:
    """The info after one step, from the new entity table and distractors."""
    outs = mod.outcomes(modules, entities)
    steps = info["steps"] + 1
    return {**info, "rng": rng, "goals": mod.track_goals(modules, info["goals"], entities),
            "outcomes": outs, "moved": info["moved"] | mod.moved(info["outcomes0"], outs),
            "gripper": entities[0], "distractors": distractors, "steps": steps,
            "truncation": (steps >= episode_length).astype(jnp.float32)}


def info_reward(modules: mod.ModuleArrays, info: dict) -> tuple[jax.Array, jax.Array]:
    """(reward, success) of the active module in this info."""
    m = info["module"]
    return mod.compute_reward(modules, m, info["outcomes"][m], info["goals"][m], info["gripper"])


def check(env: ModularGoalEnv, seed: int = 0, n_steps: int | None = None) -> None:
    """Assert the contract for `env` over one episode of random actions, under jit: shapes and
    dtypes of obs and info, reset/step purity (the same inputs give the same state), reward =
    compute_reward, success in {0, 1}, no termination and truncation exactly at the time limit.
    Raises AssertionError naming what broke."""
    assert isinstance(getattr(env, "renderable", None), bool), "env does not declare renderable"
    n = env.num_modules
    T = env.config.episode_length
    n_steps = T if n_steps is None else n_steps
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    rng = jax.random.PRNGKey(seed)
    state = reset(rng, jnp.int32(n - 1))
    again = reset(rng, jnp.int32(n - 1))
    assert _same(state, again), "reset is not a pure function of (rng, module)"
    assert set(INFO_KEYS) <= set(state.info), f"info lacks {set(INFO_KEYS) - set(state.info)}"
    assert int(state.info["module"]) == n - 1, "reset ignored the module it was given"
    actions = jax.random.uniform(jax.random.PRNGKey(seed + 1), (n_steps, env.action_size),
                                 minval=-1.0, maxval=1.0)
    for t in range(n_steps):
        _check_state(env, state, t)
        nxt = step(state, actions[t])
        assert _same(nxt, step(state, actions[t])), "step is not a pure function"
        state = nxt
    _check_state(env, state, n_steps)


def _check_state(env: ModularGoalEnv, state, t: int) -> None:
    n, g, info = env.num_modules, GOAL_SIZE, state.info
    shapes = {"obs": (state.obs.shape, (env.observation_size,)),
              "goals": (info["goals"].shape, (n, g)), "outcomes": (info["outcomes"].shape, (n, g)),
              "outcomes0": (info["outcomes0"].shape, (n, g)), "moved": (info["moved"].shape, (n,)),
              "gripper": (info["gripper"].shape, (3,)), "module": (info["module"].shape, ())}
    for name, (got, want) in shapes.items():
        assert got == want, f"step {t}: {name} has shape {got}, expected {want}"
    assert state.obs.dtype == jnp.float32, f"obs dtype {state.obs.dtype}"
    assert info["module"].dtype == jnp.int32 and info["moved"].dtype == jnp.bool_
    assert bool(jnp.all(jnp.isfinite(state.obs))), f"step {t}: non-finite observation"
    reward, success = info_reward(env.modules, info)
    assert float(state.reward) == float(reward), f"step {t}: reward != compute_reward"
    assert float(state.metrics["success"]) in (0.0, 1.0)
    assert float(state.metrics["success"]) == float(success)
    assert float(state.done) == 0.0, f"step {t}: done is set (episodes only truncate)"
    assert int(info["steps"]) == t, f"step {t}: info steps is {int(info['steps'])}"
    at_limit = float(t >= env.config.episode_length)
    assert float(info["truncation"]) == at_limit, f"step {t}: truncation {info['truncation']}"


def _same(a, b) -> bool:
    leaves_a, leaves_b = jax.tree.leaves(a), jax.tree.leaves(b)
    return len(leaves_a) == len(leaves_b) and all(
        np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(leaves_a, leaves_b)
        if not jax.dtypes.issubdtype(np.asarray(x).dtype, jax.dtypes.prng_key))
