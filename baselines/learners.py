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

    Attributes:
        init: `init(key, obs_size, num_modules, action_size, layout) -> state`.
        act: `act(state, obs, module, goal) -> action`, the noise-free (evaluation) action in
            [-1, 1].
        explore: `explore(key, action) -> action`, the exploration rollouts' noisy action.
        update: `update(state, batch, key) -> (state, metrics)`, one gradient step on a
            `replay.Transitions` minibatch; metrics are scalars (losses, Q).
        end_cycle: `end_cycle(state) -> state`, once per cycle, after its updates (targets).
    """

    init: Callable[..., Any]
    act: Callable[..., jax.Array]
    explore: Callable[[jax.Array, jax.Array], jax.Array]
    update: Callable[..., tuple[Any, dict]]
    end_cycle: Callable[[Any], Any]

    def make_policy(self, state, obs_offset: jax.Array | None = None):
        """What the agent does given what the env shows it.

        The one policy used by rollouts, evaluation, render and the Gymnasium side.

        Args:
            state (Any): the learner's state; its layout picks what the networks see.
            obs_offset: added to the observation first (a perturbed sensor), or None.

        Returns:
            (Callable): `policy(obs, module, goals, key=None, noisy=False) -> action`, with
                `goals` every module's goal, (N, 3), and `noisy` a Python bool or a traced ()
                bool.
        """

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

    def build(self, hp) -> LearnerOps:
        """Builds the learner's functions.

        Args:
            hp (ddpg.ActorCriticConfig): the agent's shared actor-critic hyperparameters.

        Returns:
            The learner's functions, closed over `hp` and the config's own fields.
        """
        ...


def to_dict(config: LearnerConfig) -> dict:
    """A learner config as JSON-ready data.

    Args:
        config: the learner's config.

    Returns:
        Its fields, with the learner's kind spelled out (`kind`).
    """
    return {"kind": type_name(config), **dataclasses.asdict(config)}
