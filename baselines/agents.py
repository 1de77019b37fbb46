"""Agents as data: one frozen config per agent, and a registry keyed by name.

An agent is everything that distinguishes CURIOUS from its baselines, and nothing else: its
module selector, whether it self-evaluates, how a minibatch is split over module buffers, how
goals are laid out for the networks, and its DDPG hyperparameters. The training program
(`train.make_train`) reads these fields; adding an agent means registering a new `Agent`
(see `example_competence.py` and docs/agents.md), never editing the training loop.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import os
import sys
from typing import Literal

from curious_bench.core import identity
from curious_bench.core.errors import UserError
from curious_bench.core.identity import added_field, renamed_field
from curious_bench.core.registry import Registry

from . import learners
from . import selectors as sel
from .ddpg import DDPG, ActorCriticConfig


@dataclasses.dataclass(frozen=True)
class Agent:
    """One agent as data: everything that sets it apart from the other agents.

    Frozen and hashable; `train.make_train` reads the fields and `to_dict` is the agent's part
    of a trial's identity.

    Attributes:
        name: the registry key (`get(name)`).
        description: one line, shown where agents are listed.
        selector: the module selector's config (`selectors.Uniform`, `LearningProgress`, ...).
        self_eval_p: share of rollouts that are noise-free self-evaluations, in [0, 1).
        interest_replay: split minibatches over the per-module "moved" buffers by the
            selector's probabilities.
        goal_layout: "modular" (M-UVFA: module descriptor plus that module's goal) or "flat"
            (every module's goal concatenated, no descriptor); see `goal_layouts`.
        actor_critic: the actor-critic hyperparameters, whatever the learner; stored under its
            first name, `ddpg`, in trial identities.
        learner: the learner's config: DDPG, TD3 (`td3.py`), ...

    Raises:
        UserError: `self_eval_p` outside [0, 1), an unknown `goal_layout`, or `interest_replay`
            with the flat layout (interest replay samples module i's buffer as module i, and
            the flat layout has no module descriptor to substitute).
    """

    name: str
    description: str
    selector: sel.SelectorConfig = sel.Uniform()
    self_eval_p: float = 0.0
    interest_replay: bool = False
    goal_layout: Literal["modular", "flat"] = "modular"
    actor_critic: ActorCriticConfig = renamed_field("ddpg", ActorCriticConfig())
    learner: learners.LearnerConfig = added_field(DDPG())

    def __post_init__(self):
        if not 0.0 <= self.self_eval_p < 1.0:
            raise UserError(f"agent {self.name!r}: self_eval_p must be in [0, 1), "
                             f"got {self.self_eval_p}")
        if self.goal_layout not in ("modular", "flat"):
            raise UserError(f"agent {self.name!r}: goal_layout must be 'modular' or 'flat', "
                             f"got {self.goal_layout!r}")
        if self.goal_layout == "flat" and self.interest_replay:
            # Interest replay samples module i's buffer *as module i* (its descriptor); the flat
            # layout has no module descriptor, so there is nothing to substitute.
            raise UserError(f"agent {self.name!r}: interest_replay needs the modular goal "
                             "layout (the flat layout has no module descriptor)")

    def to_dict(self) -> dict:
        """The agent as JSON-ready data: its part of a trial's identity.

        Returns:
            Every field under its stored name, the selector's and learner's kinds spelled
                out; the learner only when it is not DDPG, so earlier trials keep their ids.
        """
        out = {identity.stored_name(f): getattr(self, f.name) for f in dataclasses.fields(self)
               if identity.in_identity(self, f)}
        out = {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
               for k, v in out.items()}
        out["selector"] = {"kind": identity.type_name(self.selector), **out["selector"]}
        if "learner" in out:
            out["learner"] = learners.to_dict(self.learner)
        return out

    def with_window(self, window: int) -> "Agent":
        """This agent with another competence window in its selector.

        Args:
            window: the selector's new `window` (l: the queue holds 2l results).

        Returns:
            A copy with the selector's `window` replaced, or this agent itself when its
                selector has no `window` field (`LearningProgress` has one, `Uniform` one for
                its records, and so may plug-ins).
        """
        if not any(f.name == "window" for f in dataclasses.fields(self.selector)):
            return self
        return dataclasses.replace(self, selector=dataclasses.replace(self.selector,
                                                                      window=window))

    def learner_ops(self) -> learners.LearnerOps:
        """Builds the agent's learner.

        Returns:
            The learner's functions under this agent's `actor_critic` hyperparameters.
        """
        return self.learner.build(self.actor_critic)


@dataclasses.dataclass(frozen=True)
class LearnerPreset:
    """The networks and the update budget a protocol declares for every agent it runs.

    `original` changes nothing (the SPEC's 3 x 256, whatever batch the budget has), so every
    trial id from before presets existed keeps its value.

    Attributes:
        name: the registry key (`learner_preset(name)`).
        description: one line, shown where presets are listed.
        hidden: replaces each agent's actor and critic widths; None keeps the agent's own.
        batch_size: the minibatch size the protocol's budget must give (None: any); checked
            when the protocol is built.
        updates_per_episode: learner updates per collected episode the budget must give
            (None: any); checked when the protocol is built.
    """

    name: str
    description: str
    hidden: tuple[int, ...] | None = None
    batch_size: int | None = None
    updates_per_episode: float | None = None

    def apply(self, agent: Agent) -> Agent:
        """Gives `agent` this preset's networks.

        Args:
            agent: the agent to change.

        Returns:
            `agent` with `hidden` as its actor and critic widths, or `agent` itself when
                `hidden` is None.
        """
        if self.hidden is None:
            return agent
        return dataclasses.replace(agent, actor_critic=dataclasses.replace(agent.actor_critic,
                                                                   hidden=self.hidden))


_PRESETS: Registry[LearnerPreset] = Registry("learner preset")
ORIGINAL_LEARNER = _PRESETS.register("original", LearnerPreset(
    "original", "the SPEC's learner: 3 x 256 hidden units, the budget's batch"))
# The learner-efficiency study's winner (leaderboard/learnability/README.md, rows
# legacy-w128_b256_r13*): Push(cube 0) alone to a mean of 0.90 over 3 seeds at 1.33e7
# sample-updates per seed, 12.8 sample-updates per env step (40 updates at batch 256 per 16
# episodes of 50 steps).
SMALL_LEARNER = _PRESETS.register("small", LearnerPreset(
    "small", "3 x 128 hidden units, batch 256, 2.5 updates per episode (12.8 sample-updates per "
    "env step): Push alone to 0.9 in 1.3e7 sample-updates (learner-efficiency study)",
    hidden=(128, 128, 128), batch_size=256, updates_per_episode=2.5))


def learner_preset(name: str) -> LearnerPreset:
    """Looks up a registered learner preset.

    Args:
        name: the preset's name ("original", "small", ...).

    Returns:
        The preset.

    Raises:
        UserError: no preset has that name (the message lists the known ones).
    """
    return _PRESETS.get(name)


def list_learner_presets() -> list[str]:
    """Lists the learner presets.

    Returns:
        Every preset's name, in registration order.
    """
    return _PRESETS.names()


_AGENTS: Registry[Agent] = Registry("agent")
SHIPPED: frozenset[str] = frozenset()  # set once the package's own agents are registered


def register(agent: Agent, *, overwrite: bool = False) -> Agent:
    """Registers an agent under its name, so that protocols, the CLI and `get` can run it.

    Args:
        agent: the agent; registering an equal agent twice is a no-op.
        overwrite: replace an agent already registered under that name.

    Returns:
        `agent`, so that a module can write `MY_AGENT = register(Agent(...))`.

    Raises:
        UserError: the name is taken by another agent and `overwrite` is False.
    """
    return _AGENTS.register(agent.name, agent, overwrite=overwrite)


PLUGIN_GROUP = "curious_bench.agents"  # entry-point group of agents from other packages
PLUGIN_ENV = "CURIOUS_BENCH_AGENT_MODULES"  # comma-separated modules to import, for scripts
_plugins_loaded = False


def load_plugins() -> None:
    """Imports the agents that live outside this package, once.

    So the CLI, the runner and Ray workers all see them. The modules are those named by the
    `curious_bench.agents` entry-point group of any installed package, then by
    $CURIOUS_BENCH_AGENT_MODULES (comma-separated); importing a module registers its agents
    (it calls `register`).

    Raises:
        UserError: a module cannot be imported, or registers an agent under a taken name.
    """
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    names = [e.module for e in importlib.metadata.entry_points(group=PLUGIN_GROUP)]
    from_env = [n.strip() for n in os.environ.get(PLUGIN_ENV, "").split(",") if n.strip()]
    if from_env and os.getcwd() not in sys.path:
        # A console script's sys.path starts at its venv's bin/, not the working directory, so
        # `CURIOUS_BENCH_AGENT_MODULES=my_agents curious-bench run` would not find ./my_agents.py;
        # appended, so it never shadows an installed module.
        sys.path.append(os.getcwd())
    for name in names + from_env:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise UserError(f"cannot import agent module {name!r} ({PLUGIN_GROUP} entry point "
                             f"or ${PLUGIN_ENV}): {e}") from e
        except UserError as e:  # e.g. a second agent under a taken name: say whose
            raise UserError(f"agent module {name!r}: {e}") from e


def get(name: str) -> Agent:
    """Looks up a registered agent, plug-ins included (`load_plugins`).

    Args:
        name: the agent's name ("curious", "muvfa-random", "her-flat", ...).

    Returns:
        The agent.

    Raises:
        UserError: no agent has that name (the message lists the known ones).
    """
    load_plugins()
    return _AGENTS.get(name)


def mark_shipped() -> None:
    """Marks every agent registered so far as shipped (sets `SHIPPED`).

    Called by the package once it has registered its own agents: every agent registered later
    (a plug-in, a script's own) is the user's, and `protocol` runs those everywhere.
    """
    global SHIPPED
    SHIPPED = frozenset(_AGENTS)


def list_agents() -> list[str]:
    """Lists the registered agents, plug-ins included (`load_plugins`).

    Returns:
        Every agent's name, in registration order.
    """
    load_plugins()
    return _AGENTS.names()


CURIOUS = register(Agent(
    "curious",
    "CURIOUS: M-UVFA with learning-progress module selection, self-evaluation and "
    "prioritized interest replay (Colas et al., 2019)",
    selector=sel.LearningProgress(window=sel.WINDOW, eps=sel.EPSILON),
    self_eval_p=0.1, interest_replay=True))
"""Algorithm 1 of the appendix: 10 % of rollouts are noise-free self-evaluations (uniform
module) that feed the competence queues; the rest practise a module drawn from p_LP; minibatches
are split over the per-module "moved" buffers by p_LP."""

MUVFA_RANDOM = register(dataclasses.replace(
    CURIOUS, name="muvfa-random",
    description="M-UVFA with modules drawn uniformly (the paper's 'random module selection' "
                "baseline); otherwise identical to curious",
    selector=sel.Uniform(window=sel.WINDOW)))
"""CURIOUS with the selector swapped for a uniform one, and nothing else: the minibatch split
over module buffers follows the selector's probabilities, so it is uniform too (SPEC: "minibatch
split uniformly over module buffers"). It keeps self-evaluation (p = 0.1) on purpose: then the
two agents collect the same mix of noisy and noise-free episodes and differ only in the
selector, so a gap between them is the selector's; and its competence/LP records (tracked, not
used) can be plotted next to CURIOUS's. Its self-evaluations cost it 10 % of its exploration
rollouts exactly as they cost CURIOUS."""

HER_FLAT = register(Agent(
    "her-flat",
    "Flat HER: one goal made of all modules' goals concatenated, no module descriptor; "
    "success only when every module's constraint holds (plain DDPG + HER)",
    selector=sel.Uniform(), goal_layout="flat"))
"""The paper's flat baseline (SPEC section 2): the `flat` goal layout (`goal_layouts`) replaces
the M-UVFA input, HER relabelling and reward; no self-evaluation and no interest replay. Modules
are still drawn uniformly per rollout, but only to say which module the external evaluation
scores (the policy always sees every module's goal)."""
