"""Module selectors: which module each exploration rollout practises.

A selector is a triple of pure functions over a pytree state, optax-style, so CURIOUS, M-UVFA
with random modules and flat HER differ in a component rather than in a copied training loop:
  init(num_modules) -> state
  probs(state) -> (N,) selection probabilities
  update(state, module (B,), success (B,)) -> state   # final-step successes of B rollouts
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp


class ModuleSelector(NamedTuple):
    init: Callable[[int], Any]
    probs: Callable[[Any], jax.Array]
    update: Callable[[Any, jax.Array, jax.Array], Any]


def uniform() -> ModuleSelector:
    """Every module equally often (M-UVFA with random module selection)."""

    def init(num_modules: int):
        return jnp.full((num_modules,), 1.0 / num_modules)  # the state is the fixed distribution

    def probs(state):
        return state

    def update(state, module, success):
        del module, success
        return state

    return ModuleSelector(init, probs, update)


@dataclasses.dataclass(frozen=True)
class Uniform:
    """Selector config (hashable, JSON-able); `build()` gives the pure functions."""

    def build(self) -> ModuleSelector:
        return uniform()


SelectorConfig = Any  # any frozen dataclass with `build() -> ModuleSelector`


def select(selector: ModuleSelector, state, key: jax.Array, n: int) -> jax.Array:
    """(n,) module ids drawn independently from the selector's probabilities."""
    return jax.random.choice(key, selector.probs(state).shape[0], (n,), p=selector.probs(state))
