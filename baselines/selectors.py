"""Module selectors: which module each exploration rollout practises.

A selector is four pure functions over a pytree state, optax-style, so CURIOUS, M-UVFA with
random modules and flat HER differ in a component rather than in a copied training loop:
  init(num_modules) -> state
  probs(state) -> (N,) selection probabilities
  update(state, module (B,), success (B,), mask (B,) bool | None) -> state
      final-step successes of B rollouts; only rollouts with mask True count (CURIOUS feeds its
      competence queues from self-evaluation rollouts only). mask=None means all count.
  diagnostics(state) -> {"competence": (N,), "lp": (N,)}   # the appendix's Fig. 2 curves

Both built-in selectors (and the example `InverseCompetence`) are one `score_mixture` whose
weights are data in its state, so their agents share one compiled training program; they keep
the same per-module competence queues (SPEC section 2), so every agent records competence and
LP: `LearningProgress` selects by them, `Uniform` only tracks them.
The queues are fixed-size circular arrays of 2l results plus a count per module, with
w = min(size // 2, l):
  competence C = mean of the newest w results,  LP = |mean(newest w) - mean(the w before)|,
and C = LP = 0 while a module has fewer than 2 results (w = 0). This LP follows the SPEC. The
original (flowersteam/curious, `baselines/her/queues.py`) divides the difference of sums by 2w,
so its LP is half this one and recorded `lp` (Fig. 2) curves are 2x its values; selection
probabilities, which normalise |LP|, are the same. It also first updates at 3 results, not 2.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from curious_bench.core.errors import UserError
from curious_bench.core.identity import named

WINDOW = 300  # l: competence window (the queue holds 2l results)
EPSILON = 0.4  # share of uniform selection mixed into p_LP


class ModuleSelector(NamedTuple):
    """A built selector: four pure functions over a pytree state (see the module docstring).

    Attributes:
        init: `init(num_modules) -> state`.
        probs: `probs(state) -> (N,)` selection probabilities.
        update: `update(state, module, success, mask=None) -> state`: B rollouts' final-step
            successes; only those with mask True count (None: all).
        diagnostics: `diagnostics(state) -> {"competence": (N,), "lp": (N,)}`.
    """

    init: Callable[[int], Any]
    probs: Callable[[Any], jax.Array]
    update: Callable[..., Any]
    diagnostics: Callable[[Any], dict]


# ---- competence queues ---------------------------------------------------------------------

@struct.dataclass
class CompetenceQueues:
    """Each module's newest 2l self-evaluation results, as fixed-size circular arrays.

    Attributes:
        results: (N, 2l) float32, circular: result k of module i sits at slot k % 2l.
        count: (N,) int32, results ever pushed (the queue size is min(count, 2l)).
    """

    results: jax.Array
    count: jax.Array

    @property
    def window(self) -> int:
        """l, the competence window: half the queue's capacity."""
        return self.results.shape[1] // 2


def queues_init(num_modules: int, window: int = WINDOW) -> CompetenceQueues:
    """Empty competence queues.

    Args:
        num_modules: N.
        window: l; each queue holds 2l results.

    Returns:
        N empty queues of capacity 2l.

    Raises:
        ValueError: `num_modules` or `window` below 1.
    """
    if num_modules < 1 or window < 1:
        raise ValueError(f"need num_modules >= 1 and window >= 1, got {num_modules}, {window}")
    return CompetenceQueues(jnp.zeros((num_modules, 2 * window), jnp.float32),
                            jnp.zeros((num_modules,), jnp.int32))


def queues_push(queues: CompetenceQueues, module, success, mask=None) -> CompetenceQueues:
    """Pushes results in batch order (a module may appear several times in one batch).

    Args:
        queues: the queues.
        module (jax.Array): (B,) module ids.
        success (jax.Array): (B,) final-step successes.
        mask (jax.Array | None): (B,) bool, only results with mask True are pushed; None
            pushes all.

    Returns:
        The queues with the results pushed.
    """
    module = jnp.asarray(module, jnp.int32).reshape(-1)
    success = jnp.asarray(success, jnp.float32).reshape(-1)
    mask = jnp.ones(module.shape, bool) if mask is None else jnp.asarray(mask, bool).reshape(-1)
    capacity = queues.results.shape[1]

    def push(q, item):
        m, s, keep = item
        slot = q.count[m] % capacity
        results = q.results.at[m, slot].set(jnp.where(keep, s, q.results[m, slot]))
        return CompetenceQueues(results, q.count.at[m].add(keep.astype(jnp.int32))), None

    return jax.lax.scan(push, queues, (module, success, mask))[0]


def competence_and_lp(queues: CompetenceQueues) -> tuple[jax.Array, jax.Array]:
    """Competence and learning progress from each module's newest 2w results.

    With w = min(size // 2, l): C = mean of the newest w results, LP = |mean(newest w) -
    mean(the w before)|; both 0 while a module has fewer than 2 results.

    Args:
        queues: the queues.

    Returns:
        (N,) competence C and (N,) |LP|.
    """
    capacity = queues.results.shape[1]
    size = jnp.minimum(queues.count, capacity)
    w = jnp.minimum(size // 2, queues.window)[:, None]
    age = (queues.count[:, None] - 1 - jnp.arange(capacity)) % capacity  # 0 = newest
    newest = (age < w).astype(jnp.float32)
    before = ((age >= w) & (age < 2 * w)).astype(jnp.float32)
    denom = jnp.maximum(w[:, 0], 1).astype(jnp.float32)
    c_new = (queues.results * newest).sum(1) / denom
    c_old = (queues.results * before).sum(1) / denom
    return c_new, jnp.abs(c_new - c_old)


def _diagnostics(queues: CompetenceQueues) -> dict:
    competence, lp = competence_and_lp(queues)
    return {"competence": competence, "lp": lp}


def eps_mixture(scores: jax.Array, eps) -> jax.Array:
    """Mixes scores with uniform: eps/N + (1 - eps) * scores / sum(scores).

    Args:
        scores: (..., N) non-negative scores.
        eps (float | jax.Array): the uniform share.

    Returns:
        (..., N) probabilities; uniform while every score is 0.
    """
    return _mixture(scores, eps / scores.shape[-1], 1.0 - eps)


def _mixture(scores: jax.Array, floor, share) -> jax.Array:
    """floor + scores * (share * (1 / sum(scores))) (floor = eps/N, share = 1 - eps, Python
    floats or traced scalars); uniform while every score is 0. Written in the order XLA:CPU
    evaluated `eps/N + (1 - eps) * scores / sum` when eps was a constant of the training program
    (it divides by a broadcast sum as a multiply by its reciprocal and folds the constant into
    that), so the shared program keeps the floats of the committed results."""
    n = scores.shape[-1]
    total = scores.sum(-1, keepdims=True)
    inverse = 1.0 / jnp.where(total > 0, total, 1.0)
    mixed = floor + scores * (share * inverse)
    return jnp.where(total > 0, mixed, 1.0 / n)


# ---- score mixtures: the built-in selectors, weights as data --------------------------------

@struct.dataclass
class MixtureState:
    """A score-mixture selector's state: the competence queues and the mixture's numbers.

    The numbers, which make it uniform, CURIOUS or inverse-competence, are data, not constants
    of the program, so agents that differ only in them run one compiled training program
    (`program_functions`).

    Attributes:
        queues: the competence queues.
        lp_weight: () float32; score_i = lp_weight |LP_i| + gap_weight (1 - C_i).
        gap_weight: () float32.
        floor: () float32, eps / N: every module's share before the scores.
        share: () float32, 1 - eps: the share split in proportion to the scores.
    """

    queues: CompetenceQueues
    lp_weight: jax.Array
    gap_weight: jax.Array
    floor: jax.Array
    share: jax.Array


def _mixture_init(num_modules: int, *, window: int, lp_weight: float, gap_weight: float,
                  eps: float) -> MixtureState:
    # eps / N and 1 - eps in Python (double, then float32), as constants of a program would be.
    return MixtureState(queues_init(num_modules, window),
                        *(jnp.asarray(x, jnp.float32) for x in
                          (lp_weight, gap_weight, eps / num_modules, 1.0 - eps)))


def _mixture_probs(state: MixtureState) -> jax.Array:
    competence, lp = competence_and_lp(state.queues)
    scores = state.lp_weight * lp + state.gap_weight * (1.0 - competence)
    return _mixture(scores, state.floor, state.share)


def _mixture_update(state: MixtureState, module, success, mask=None) -> MixtureState:
    return state.replace(queues=queues_push(state.queues, module, success, mask))


def _mixture_diagnostics(state: MixtureState) -> dict:
    return _diagnostics(state.queues)


def score_mixture(window: int = WINDOW, *, lp_weight: float = 0.0, gap_weight: float = 0.0,
                  eps: float = 1.0) -> ModuleSelector:
    """A selector that mixes learning progress and competence gap with uniform.

    p(M_i) = eps/N + (1 - eps) s_i / sum_j s_j with s_i = lp_weight |LP_i| + gap_weight
    (1 - C_i), from the competence queues; uniform while every s_i is 0. Its functions are the
    same objects whatever the weights (only `init` differs), which is how the runner knows that
    two such agents share a compiled program.

    Args:
        window: l, the competence window.
        lp_weight: weight of |LP_i| in s_i.
        gap_weight: weight of 1 - C_i in s_i.
        eps: the uniform share.

    Returns:
        The selector's functions.
    """
    init = functools.partial(_mixture_init, window=window, lp_weight=lp_weight,
                             gap_weight=gap_weight, eps=eps)
    return ModuleSelector(init, _mixture_probs, _mixture_update, _mixture_diagnostics)


def program_functions(selector: ModuleSelector) -> tuple:
    """What of a built selector the compiled training program depends on.

    Selectors built by `score_mixture` all give the same; a selector whose functions are
    closures made per build gives its own.

    Args:
        selector: the built selector.

    Returns:
        Its functions other than `init` (whose output enters the program as data).
    """
    return selector.probs, selector.update, selector.diagnostics


# ---- the selectors -------------------------------------------------------------------------

def uniform(window: int = WINDOW) -> ModuleSelector:
    """Every module equally often (M-UVFA with random module selection).

    The score mixture with eps = 1; it still keeps the competence queues, so its runs record
    competence and LP like CURIOUS's.

    Args:
        window: l, the competence window (for the records only).

    Returns:
        The selector's functions.
    """
    return score_mixture(window, eps=1.0)


def learning_progress(window: int = WINDOW, eps: float = EPSILON) -> ModuleSelector:
    """CURIOUS's selector: p(M_i) = eps/N + (1 - eps) |LP_i| / sum_j |LP_j| (SPEC section 2).

    Args:
        window: l, the competence window.
        eps: the uniform share.

    Returns:
        The selector's functions.
    """
    return score_mixture(window, lp_weight=1.0, eps=eps)


def _check_window_eps(window: int, eps: float | None = None):
    if window < 1:
        raise UserError(f"selector window must be >= 1, got {window}")
    if eps is not None and not 0.0 <= eps <= 1.0:
        raise UserError(f"selector eps must be in [0, 1], got {eps}")


@named("Uniform")
@dataclasses.dataclass(frozen=True)
class Uniform:
    """The uniform selector's config (hashable, JSON-able); `build()` gives its functions.

    Attributes:
        window: l, the competence window, for the records only.

    Raises:
        UserError: `window` below 1.
    """

    window: int = WINDOW

    def __post_init__(self):
        _check_window_eps(self.window)

    def build(self) -> ModuleSelector:
        """Returns `uniform(window)`."""
        return uniform(self.window)


@named("LearningProgress")
@dataclasses.dataclass(frozen=True)
class LearningProgress:
    """CURIOUS's learning-progress selector's config: window l, queue 2l, eps-uniform mixture.

    Attributes:
        window: l, the competence window (the queue holds 2l results).
        eps: share of uniform selection mixed into p_LP, in [0, 1].

    Raises:
        UserError: `window` below 1 or `eps` outside [0, 1].
    """

    window: int = WINDOW
    eps: float = EPSILON

    def __post_init__(self):
        _check_window_eps(self.window, self.eps)

    def build(self) -> ModuleSelector:
        """Returns `learning_progress(window, eps)`."""
        return learning_progress(self.window, self.eps)


SelectorConfig = Any  # any frozen dataclass with `build() -> ModuleSelector`


def select(selector: ModuleSelector, state, key: jax.Array, n: int) -> jax.Array:
    """Draws modules from the selector's probabilities.

    Args:
        selector: the selector's functions.
        state (Any): its state.
        key: PRNG key.
        n: how many.

    Returns:
        (n,) module ids, drawn independently.
    """
    p = selector.probs(state)
    return jax.random.choice(key, p.shape[0], (n,), p=p)


def minibatch_split(probs: jax.Array, n: int) -> jax.Array:
    """Splits a minibatch's n slots over modules by `probs` (prioritized interest replay).

    Module i gets floor(n p_i) slots, and the n - sum floor(n p_i) leftover slots go one each
    to the modules with the largest remainders n p_i - floor(n p_i) (ties: lower module id
    first; Hamilton's method). So the split is deterministic, sums to n and is the integer
    split closest to n p.

    Args:
        probs: (N,) module probabilities p.
        n: the minibatch size.

    Returns:
        (n,) int32 module ids, sorted.

    Raises:
        ValueError: `n` below 1.
    """
    if n < 1:
        raise ValueError(f"minibatch size must be >= 1, got {n}")
    exact = probs * n
    base = jnp.floor(exact)
    leftover = n - base.sum()
    order = jnp.argsort(-(exact - base), stable=True)
    rank = jnp.zeros(probs.shape[0], jnp.int32).at[order].set(jnp.arange(probs.shape[0]))
    counts = base + (rank < leftover)
    ids = jnp.searchsorted(jnp.cumsum(counts), jnp.arange(n), side="right")
    return jnp.minimum(ids, probs.shape[0] - 1).astype(jnp.int32)
