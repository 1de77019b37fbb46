"""The learner seam: what the training loop needs from an off-policy actor-critic learner.

An agent names its learner with a frozen, hashable config that has `build(hp) -> LearnerOps`
(as selectors have `build()`); `hp` is the agent's shared actor-critic hyperparameters
(`ddpg.ActorCriticConfig`: gamma, Polyak, learning rates, action L2, exploration noise, hidden
sizes).
The training loop (`train.py`), evaluation, `curious-bench render` and any other caller act and
learn only through these functions, so a new learner is one file (see `td3.py`, the worked
example) and one `dataclasses.replace(agent, learner=...)`.

A learner's state is any pytree with `norm` (the running input normaliser, which the loop
updates) and a static `layout` (the goal layout, `goal_layouts`); everything else is its own.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Protocol

import jax
import jax.numpy as jnp

from curious_bench.core.identity import type_name


@dataclasses.dataclass(frozen=True)
class LearnerOps:
    """Pure, jittable functions of one learner (closed over its hyperparameters).

    init(key, obs_size, num_modules, action_size, layout) -> state
    act(state, obs, module, goal) -> action          noise-free (evaluation) action in [-1, 1]
    explore(key, action) -> action                   the exploration rollouts' noisy action
    update(state, batch, key) -> (state, metrics)    one gradient step on a `replay.Transitions`
                                                     minibatch; metrics: scalars (losses, Q)
    end_cycle(state) -> state                        once per cycle, after its updates (targets)
    """

    init: Callable[..., Any]
    act: Callable[..., jax.Array]
    explore: Callable[[jax.Array, jax.Array], jax.Array]
    update: Callable[..., tuple[Any, dict]]
    end_cycle: Callable[[Any], Any]

    def make_policy(self, state, obs_offset: jax.Array | None = None):
        """`policy(obs, module, goals, key=None, noisy=False) -> action`: what the agent does
        given what the env shows it (`goals`: every module's goal, (N, 3); the state's layout
        picks what the networks see). `noisy` is a Python bool or a traced () bool; `obs_offset`
        is added to the observation first (a perturbed sensor). The one policy used by rollouts,
        evaluation, render and the Gymnasium side."""

        def policy(obs, module, goals, key=None, noisy=False):
            if obs_offset is not None:
                obs = obs + obs_offset
            action = self.act(state, obs, module, state.layout.policy_goal(goals, module))
            if noisy is not False:
                action = jnp.where(noisy, self.explore(key, action), action)
            return action

        return policy


class LearnerConfig(Protocol):
    """A learner as agent data: frozen, hashable and JSON-able (part of a trial's identity)."""

    def build(self, hp) -> LearnerOps: ...


def to_dict(config: LearnerConfig) -> dict:
    """JSON-ready, with the learner's kind spelled out."""
    return {"kind": type_name(config), **dataclasses.asdict(config)}
