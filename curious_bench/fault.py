"""Around a sensory fault (SPEC finding 5): what the faulted module's records did before and
after it, per seed, and each agent against the baseline.

The fault is read from each trial's stored config (`perturbation`), so any run with one, the
`perturbation` protocol's or a custom budget's, gets the same measures.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from curious_bench import stats
from curious_bench.store import Trial

WINDOW = 8  # epochs before and after the fault over which the selection share is averaged


@dataclasses.dataclass(frozen=True)
class Fault:
    module: str
    epoch: int  # epochs done before it: the last unperturbed record is this epoch's
    env_steps: float  # training env steps per seed before it


def fault_of(trial: Trial) -> Fault | None:
    """The trial's sensory fault, None when it ran without one (or ended before it)."""
    spec = json.loads(trial.meta["config_json"]).get("perturbation")
    if spec is None:
        return None
    epoch = int(spec["after_epochs"])
    steps = trial.epochs["env_steps"]
    if not 1 <= epoch < len(steps):
        return None
    return Fault(spec["module"], epoch, float(steps[epoch - 1]))


def seed_measures(trial: Trial, fault: Fault) -> dict[str, float]:
    """One seed around the fault: the module's eval success at the last epoch before it
    (`before`) and at the first after it (`after`), the drop between them, its mean eval success
    after it, its selection probability at the fault and averaged over `WINDOW` epochs either
    side, the env steps from the fault until that probability first reached twice its value at
    the fault (NaN when twice that exceeds 1; `doubled_censored` when it never did), and its LP
    at the fault and at most after it."""
    m, a = trial.module_names.index(fault.module), fault.epoch
    success = trial.epochs["eval_success"][:, m]
    out = dict(before=success[a - 1], after=success[a], drop=success[a - 1] - success[a],
               mean_after=float(np.mean(success[a:])))
    probs = trial.epochs.get("selector_probs")
    if probs is not None and np.isfinite(probs[:, m]).all():
        p = probs[:, m]
        reached = p[a:] >= 2 * p[a - 1]
        steps = trial.epochs["env_steps"][a:] - fault.env_steps
        out.update(share_at=p[a - 1], share_before=float(p[max(0, a - WINDOW):a].mean()),
                   share_after=float(p[a:a + WINDOW].mean()),
                   doubled=(math.nan if 2 * p[a - 1] > 1 else
                            float(steps[np.argmax(reached)] if reached.any() else steps[-1])),
                   doubled_censored=bool(2 * p[a - 1] <= 1 and not reached.any()))
    lp = trial.epochs.get("lp")
    if lp is not None and np.isfinite(lp[:, m]).all():
        out.update(lp_at=lp[a - 1, m], lp_max_after=float(lp[a:, m].max()))
    return {k: float(v) if not isinstance(v, bool) else v for k, v in out.items()}


def recovery_times(trials: list[Trial], fault: Fault, threshold: float) -> stats.Censored:
    """Per seed: env steps from the fault until the module's eval success (through the faulty
    sensor) first reached `threshold`, censored at the budget less the fault."""
    return stats.seeds_time_to_competence(trials, fault.module, threshold, fault.env_steps)


@dataclasses.dataclass(frozen=True)
class AgentSummary:
    agent: str
    seeds: int
    measures: dict[str, np.ndarray]  # name -> (seeds,) from `seed_measures`
    recovery: dict[float, stats.Censored]  # threshold -> times


def summarize(agent: str, trials: list[Trial], fault: Fault) -> AgentSummary:
    per_seed = [seed_measures(t, fault) for t in trials]
    names = dict.fromkeys(k for s in per_seed for k in s)
    measures = {k: np.array([s.get(k, np.nan) for s in per_seed], float) for k in names}
    return AgentSummary(agent, len(trials), measures,
                        {h: recovery_times(trials, fault, h)
                         for h in stats.COMPETENCE_THRESHOLDS})


def comparisons(mine: AgentSummary, base: AgentSummary) -> dict[str, float]:
    """One-tailed exact Mann-Whitney p that `mine` does better: recovers earlier (each
    threshold), has a higher mean eval success after the fault, gives the module more of its
    rollouts after the fault."""
    out = {f"t{round(100 * h)} after the fault": stats.time_pvalues(*mine.recovery[h],
                                                                   *base.recovery[h])[0]
           for h in stats.COMPETENCE_THRESHOLDS}
    for name, label in (("mean_after", "mean success after"), ("share_after", "selection after")):
        if name in mine.measures and name in base.measures:
            out[label] = stats.pvalues(mine.measures[name], base.measures[name])[0]
    return out
