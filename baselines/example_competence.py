"""A worked example of adding an agent without touching the training loop (docs/agents.md:
"Adding an agent"): the fourth registered baseline, `inverse-competence`.

It practises what it is worst at: p(M_i) = eps/N + (1 - eps) (1 - C_i) / sum_j (1 - C_j), with
C_i the competence from the same self-evaluation queues CURIOUS uses (uniform while every
module is fully competent). Unlike learning progress it cannot tell "not yet learned" from
"unlearnable", so distractor modules (C = 0 forever) keep the largest share: a useful contrast
with CURIOUS on tasks with distractors.

Everything new lives here: a frozen selector config with `build()`, and one `register` call.
Its selector is a score mixture (`selectors.score_mixture`) with weight 1 on the competence gap
1 - C_i instead of on |LP_i|, so it reuses the queues, self-evaluation, interest replay and
records as they are, and runs the same compiled training program as `curious` and
`muvfa-random` (its weights are data). A selector that is not such a mixture writes its own
four functions (`selectors.ModuleSelector`) and compiles a program of its own.
"""

from __future__ import annotations

import dataclasses

from curious_bench.core.errors import UserError
from curious_bench.core.identity import named

from . import agents
from . import selectors as sel


def inverse_competence(window: int = sel.WINDOW, eps: float = sel.EPSILON) -> sel.ModuleSelector:
    """A selector drawing modules in proportion to 1 - competence, mixed with eps uniform."""
    return sel.score_mixture(window, gap_weight=1.0, eps=eps)


@named("InverseCompetence")
@dataclasses.dataclass(frozen=True)
class InverseCompetence:
    """Selector config: hashable and JSON-able, so it is part of a trial's identity."""
    window: int = sel.WINDOW
    eps: float = sel.EPSILON

    def __post_init__(self):
        if self.window < 1 or not 0.0 <= self.eps <= 1.0:
            raise UserError(f"InverseCompetence needs window >= 1 and eps in [0, 1], "
                            f"got window={self.window}, eps={self.eps}")

    def build(self) -> sel.ModuleSelector:
        return inverse_competence(self.window, self.eps)


INVERSE_COMPETENCE = agents.register(dataclasses.replace(
    agents.CURIOUS, name="inverse-competence",  # not get(): that loads plugins mid-import
    description="CURIOUS with modules drawn in proportion to 1 - competence (eps-mixed) "
                "instead of learning progress; a worked example of adding an agent",
    selector=InverseCompetence()))
