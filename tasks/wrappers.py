"""Wrappers for generic (brax-style) training loops over the task family."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper


class EpisodeResetWrapper(Wrapper):
    """Auto-reset that really resets: new cubes, module and goal for every episode.

    brax's AutoResetWrapper restores a cached first state, so each env slot would replay one
    module and goal for the whole run (brax #167). At the step that ends an episode the
    returned state is the fresh episode's (its obs, info, pipeline state), but `reward` and
    `metrics` (e.g. `success`) stay the finished step's, as in brax's own wrapper, since that
    final step is the one a sparse-reward task is judged on; its observation is kept in
    `info["final_obs"]` and its `truncation` flag survives the reset, so a learner can still
    bootstrap through the time limit.
    """

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state.info["final_obs"] = state.obs
        return state

    def step(self, state: State, action: jax.Array) -> State:
        state = self.env.step(state, action)
        state.info["final_obs"] = state.obs
        walk_rng, reset_rng = jax.random.split(state.info["rng"])
        state.info["rng"] = walk_rng
        fresh = self.reset(reset_rng)
        ended = state.info["truncation"] > 0
        merged = jax.tree.map(lambda new, old: jnp.where(ended, new, old), fresh, state)
        merged.info["truncation"] = state.info["truncation"]
        merged.info["final_obs"] = state.obs
        return merged.replace(reward=state.reward, metrics=state.metrics)
