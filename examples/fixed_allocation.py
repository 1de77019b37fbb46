"""A plug-in agent with a plug-in selector: fixed module shares in place of learning progress.

`fixed-push` is CURIOUS (self-evaluation, interest replay, learner) with its rollouts and its
minibatches split by fixed shares on the 4-module task `ModularFetch-4M-v2` (reach, push0,
pickplace0, stack0on1): 0.6 to Push and the eps floor of CURIOUS (0.1, eps 0.4 over 4
modules) to Reach and Stack, the rest to Pick&Place. It asks whether more practice of Push
speeds Push at all, apart from when an LP selector would give it.

    CURIOUS_BENCH_AGENT_MODULES=fixed_allocation curious-bench run --protocol develop \\
        --agent fixed-push --seeds 106 107 --store STORE

A selector is any frozen dataclass with `build() -> selectors.ModuleSelector`, named for trial
identities with `identity.named`.
"""

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from curious_bench.baselines import agents, selectors
from curious_bench.core.errors import UserError
from curious_bench.core.identity import named


@struct.dataclass
class FixedState:
    """Competence queues for the records, and the fixed shares as data.

    Attributes:
        queues: the competence queues (self-evaluations only; they do not steer selection).
        shares: (N,) float32 selection probabilities.
    """

    queues: selectors.CompetenceQueues
    shares: jax.Array


def _probs(state: FixedState) -> jax.Array:
    return state.shares


def _update(state: FixedState, module, success, mask=None) -> FixedState:
    return state.replace(queues=selectors.queues_push(state.queues, module, success, mask))


def _diagnostics(state: FixedState) -> dict:
    competence, lp = selectors.competence_and_lp(state.queues)
    return {"competence": competence, "lp": lp}


@named("FixedShares")
@dataclasses.dataclass(frozen=True)
class FixedShares:
    """Fixed selection probabilities, one per module in the task's order.

    Attributes:
        shares: the probabilities, each >= 0, summing to 1.
        window: l, the competence window, for the records only.

    Raises:
        UserError: a negative share, shares not summing to 1, or `window` below 1; at `init`,
            a task whose module count is not the number of shares.
    """

    shares: tuple[float, ...]
    window: int = selectors.WINDOW

    def __post_init__(self):
        if not self.shares or min(self.shares) < 0 or abs(sum(self.shares) - 1.0) > 1e-6:
            raise UserError(f"FixedShares: shares must be >= 0 and sum to 1, got {self.shares}")
        if self.window < 1:
            raise UserError(f"selector window must be >= 1, got {self.window}")

    def build(self) -> selectors.ModuleSelector:
        """Returns the selector's functions; `init` checks the task's module count."""
        def init(num_modules: int) -> FixedState:
            if num_modules != len(self.shares):
                raise UserError(f"FixedShares has {len(self.shares)} shares for a task of "
                                f"{num_modules} modules")
            return FixedState(selectors.queues_init(num_modules, self.window),
                              jnp.asarray(self.shares, jnp.float32))

        return selectors.ModuleSelector(init, _probs, _update, _diagnostics)


FIXED_PUSH = agents.register(dataclasses.replace(
    agents.get("curious"), name="fixed-push",
    description="CURIOUS with fixed shares on the 4-module task: Push 0.6, Reach and Stack "
                "0.1, Pick&Place 0.2",
    selector=FixedShares((0.1, 0.6, 0.2, 0.1))))
