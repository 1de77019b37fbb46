"""Protocols as versioned data, and the identity of a trial.

A `Protocol` fixes everything that makes two results comparable: task ids, agents, seeds and the
budget (a `baselines.train.TrainConfig`: episodes and updates per epoch, epochs, evaluation
rollouts, batch and buffer sizes). Change what a protocol means and you bump its `version`, so
old store rows are never mistaken for new ones: a trial's id hashes the fully resolved config.

    smoke  CI: the pure-JAX stand-in task, tiny budget
    quick  a CPU user's first run: the 4-module task, and Reach among 15 distractors; 5 seeds
    allocation  Reach among 15 distractors with 8 self-evaluations per module and epoch: does
           selection put the updates where the learnable module is (finding 2); 10 seeds
    develop  cube modules on a CPU: the paper's task 4M with the small learner
    perturbation  allocation's task with a fault on Reach's sensor once it is mastered: does
           selection re-focus and recover sooner (finding 5); 10 seeds
    learnability, learnability-small  one cube module alone, to 0.9 (the budget's stop_at)
    paper  SPEC §3: 10 seeds at the original budget, batch 4 864 (GPU or cluster)
    paper-perturbation  paper on 4M with a sensory fault on cube 0 after 250 epochs (finding 5)

A scaling study is a protocol too, one whose tasks are the points of one or two series
(`Point`: a task and its number of modules): `scaling-smoke`, `scaling-reduced`,
`scaling-allocation`, `scaling-full`, run by
`curious-bench scaling --study <name>` (or `run --protocol scaling-<name>`) and reported
against the number of modules by `curious_bench.scaling`. One registry holds them all.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
from typing import Any

from curious_bench import tasks
from curious_bench.baselines import agents as agent_registry
from curious_bench.baselines.train import SensorPerturbation, TrainConfig
from curious_bench.core import identity
from curious_bench.core.errors import UserError
from curious_bench.core.registry import lookup

STANDIN_TASK = "PointPush-Standin-v1"

# Budgets in one place. Each CPU tier is sized from what a module needs to be learned (the
# learnability protocols' sample-updates, leaderboard/learnability/) and from the
# self-evaluations per module and epoch that selection needs (`tier_summary`); measured costs
# are in docs/running.md and the dated notes.
BUDGETS: dict[str, TrainConfig] = {
    "smoke": TrainConfig(n_envs=2, n_epochs=2, cycles_per_epoch=2, n_updates=2, batch_size=16,
                         buffer_episodes=8, n_eval=4),
    # quick v3: 160 rollouts (16 self-evaluations: one per module of a 16-module task) and
    # 600 updates at batch 256 per epoch, 10 epochs: 80 000 env steps and 1.54 M sample-updates
    # per seed, every episode kept.
    "quick": TrainConfig(n_envs=32, n_epochs=10, cycles_per_epoch=5, n_updates=120,
                         batch_size=256, buffer_episodes=1_600, n_eval=20),
    # allocation v1: quick's updates (600 at batch 256 per epoch, 10 epochs) with 8x its
    # rollouts (1 280 per epoch), so that on 16 modules each module gets 8 self-evaluations per
    # epoch instead of 1: LP can then see Reach's first successes while uniform selection still
    # spends 15/16 of its updates on distractors: 640 000 env steps and 1.54 M sample-updates
    # per seed, every episode kept.
    "allocation": TrainConfig(n_envs=256, n_epochs=10, cycles_per_epoch=5, n_updates=120,
                              batch_size=256, buffer_episodes=12_800, n_eval=20),
    # The allocation scaling study v1: allocation v1's totals (640 000 env steps and
    # 1.54 M sample-updates per seed, the same 2.4 sample-updates per env step) in 40 epochs of
    # 16 000 env steps instead of 10 of 64 000, so that a time to 0.9 is resolved to 16 000.
    # Per env step every module gets the same self-evaluations as in allocation.
    "scaling-allocation": TrainConfig(n_envs=64, n_epochs=40, cycles_per_epoch=5, n_updates=30,
                                      batch_size=256, buffer_episodes=12_800, n_eval=20),
    # perturbation v1: allocation's rates (2.4 sample-updates per env step, 20 evaluation
    # episodes, 12 800 episodes kept) in epochs of 32 000 env steps, so that a recovery is
    # resolved to 32 000: 64 epochs, 2.048 M env steps per seed. Its fault comes after 24
    # epochs, past every allocation v2 seed's time to Reach 0.9 (tests/test_protocol.py checks
    # the margin), and leaves 40 epochs, twice the replay buffer's turnover, to relearn.
    "perturbation": TrainConfig(n_envs=128, n_epochs=64, cycles_per_epoch=5, n_updates=60,
                                batch_size=256, buffer_episodes=12_800, n_eval=20),
    # develop v1: the `small` learner preset (3 x 128, batch 256, 40 updates per 16
    # episodes: 12.8 sample-updates per env step) on R2P4D, 1.6 M env steps and 2.05e7
    # sample-updates per seed in 40 epochs of 40 000 env steps.
    "develop-v1": TrainConfig(n_envs=16, n_epochs=40, cycles_per_epoch=50, n_updates=40,
                              batch_size=256, buffer_episodes=20_000, n_eval=60),
    # develop v2: v1's epochs, 120 of them (4.8 M env steps and 6.1e7 sample-updates per
    # seed): the most within 3 h per agent on 2 cores (notes/2026-12-22-develop-v2.md).
    "develop": TrainConfig(n_envs=16, n_epochs=120, cycles_per_epoch=50, n_updates=40,
                           batch_size=256, buffer_episodes=20_000, n_eval=60),
    # The develop pilot v1: develop v1's epochs, 60 of them (2.4 M env steps per seed), to see
    # whether CURIOUS moves its rollouts to Push once Reach's LP is gone (window scaled).
    "develop-pilot": TrainConfig(n_envs=16, n_epochs=60, cycles_per_epoch=50, n_updates=40,
                                 batch_size=256, buffer_episodes=20_000, n_eval=60),
    # learnability v1: one module alone at the original's learner budget (its 19 workers: 38
    # episodes and 40 updates at batch 4 864 per cycle, 50 cycles; 95 000 env steps and 9.7e6
    # sample-updates per epoch), every episode kept; a seed ends once it has held 0.9 for two
    # epochs.
    "learnability": TrainConfig(n_envs=38, n_epochs=22, cycles_per_epoch=50, n_updates=40,
                                batch_size=4_864, buffer_episodes=40_000, n_eval=40,
                                stop_at=0.9),
    # learnability-small v1: the `small` preset's budget on one module (the learner-efficiency
    # winner's run: 16 episodes and 40 updates at batch 256 per cycle, 100 cycles; 80 000 env
    # steps and 1.02e6 sample-updates per epoch), to 0.9 held two epochs.
    "learnability-small": TrainConfig(n_envs=16, n_epochs=20, cycles_per_epoch=100, n_updates=40,
                                      batch_size=256, buffer_episodes=40_000, n_eval=40,
                                      stop_at=0.9),
    # The reduced scaling study v3: quick's budget.
    "scaling-reduced": TrainConfig(n_envs=32, n_epochs=10, cycles_per_epoch=5, n_updates=120,
                                   batch_size=256, buffer_episodes=1_600, n_eval=20),
    # SPEC §2/§3: 19 workers x 2 rollouts x 25 cycles = 950 episodes and 25 x 100 = 2 500
    # updates per epoch, 316 epochs, 95 evaluation rollouts. The original averaged 19 workers'
    # gradients of 256 transitions each: one update saw 4 864 transitions. It never evicted an
    # episode (300 200 per run); we keep the newest 150 100 (7.5 M transitions, half the
    # run), so that 10 vmapped seeds of the 4M4D task fit one 80 GB GPU (`replay_bytes`).
    "paper": TrainConfig(n_envs=38, n_epochs=316, cycles_per_epoch=25, n_updates=100,
                         batch_size=4_864, buffer_episodes=150_100, n_eval=95),
}


# The paper's LP window as a time constant of its budget (SPEC §3): on 4M4D (8 modules), 950
# episodes per epoch for 316 epochs with p_eval 0.1 give each module 3 752.5 self-evaluations
# (they are drawn uniformly, whatever the selector), and its queue of 2 x 300 holds this share
# of them: it fills after 16 % of the run.
PAPER_QUEUE_SHARE = 2 * 300 / (0.1 * 950 * 316 / 8)


def scaled_window(train: TrainConfig, n_modules: int, self_eval_p: float) -> int:
    """The LP window l whose queue (2 l) holds the paper's share of a module's self-evaluations
    in a run of budget `train`: the paper's time constant translated to this budget."""
    per_module = self_eval_p * train.n_envs * train.cycles_per_epoch * train.n_epochs / n_modules
    return max(1, round(PAPER_QUEUE_SHARE * per_module / 2))


DEFAULT_BASELINE = "muvfa-random"  # the agent every mark compares against, unless told
DEFAULT_CHUNK_EPOCHS = 1  # a protocol's epochs per jitted call unless it says otherwise
DISTRACTORS, ACHIEVABLE = "distractors", "achievable"
STUDY_PREFIX = "scaling-"  # a study `reduced` is the protocol `scaling-reduced`


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of a scaling series: a registered task with `n_modules` modules."""

    series: str
    n_modules: int
    task_id: str


def distractor_point(d: int, base: str = "4M") -> Point:
    """The `base` task (`4M`: the paper's 4 modules; `1A`: Reach alone) plus d distractors."""
    n_base = {"4M": 4, "1A": 1}[base]
    return Point(DISTRACTORS, n_base + d, tasks.fetch_id(base if d == 0 else f"{base}{d}D"))


def achievable_point(n: int) -> Point:
    return Point(ACHIEVABLE, n, tasks.fetch_id(f"{n}A"))


def tier_summary(train: TrainConfig, num_modules: int, self_eval_p: float = 0.1,
                 episode_length: int = 50) -> dict:
    """What a budget gives per seed: env steps, sample-updates and their ratio, and the
    self-evaluations each module gets per epoch when they are spread uniformly over
    `num_modules` modules (CURIOUS's competence queues only see those)."""
    episodes = train.n_envs * train.cycles_per_epoch
    env_steps = episodes * episode_length * train.n_epochs
    sample_updates = train.n_updates * train.cycles_per_epoch * train.batch_size * train.n_epochs
    per_epoch = self_eval_p * episodes / num_modules
    return {"env_steps": env_steps, "sample_updates": sample_updates,
            "sample_updates_per_env_step": sample_updates / env_steps,
            "self_evals_per_module_per_epoch": per_epoch,
            "self_evals_per_module": per_epoch * train.n_epochs}


def replay_bytes(train: TrainConfig, task_id: str) -> int:
    """Bytes of one seed's replay buffer under `train` on `task_id` (shapes only, no memory)."""
    import jax

    from curious_bench.baselines import replay

    config = tasks.task_config(task_id)
    shapes = jax.eval_shape(lambda: replay.init(train.buffer_episodes, config.episode_length,
                                                config.observation_size, len(config.modules)))
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(shapes))


@dataclasses.dataclass(frozen=True)
class PrimaryMeasure:
    """A protocol's pre-registered comparison: per seed, the env steps until the mean eval
    success of `modules` first reaches `threshold` (censored at the budget); `agent` earlier
    than `baseline` by the one-tailed exact Mann-Whitney U test (`stats.time_pvalues`: a
    censored time is later than every observed one), significant at p < `alpha`, looked at
    once. The leaderboard reports it on the rows of its protocol and version. `since_fault`:
    the time counts from the protocol's sensory fault (`Protocol.fault_env_steps`), and only
    evaluations after it count (a recovery, censored at the budget less the fault)."""

    modules: tuple[str, ...]
    threshold: float
    agent: str
    baseline: str
    alpha: float = 0.01
    since_fault: bool = False

    @property
    def name(self) -> str:
        modules = (self.modules[0] if len(self.modules) == 1
                   else f"mean of {', '.join(self.modules)}")
        return (f"t{round(100 * self.threshold)}({modules})"
                + (" after the fault" if self.since_fault else ""))


@dataclasses.dataclass(frozen=True)
class Protocol:
    name: str
    version: int
    description: str
    tasks: tuple[str, ...]
    agents: tuple[str, ...]
    seeds: tuple[int, ...]
    train: TrainConfig
    # epochs per jitted call: checkpoints in between (not in any id)
    chunk_epochs: int = DEFAULT_CHUNK_EPOCHS
    perturbation: SensorPerturbation | None = None  # a sensory fault during the run (finding 5)
    # A scaling study's series (its tasks are their points'), the module whose time to
    # competence its tables plot (one every point has), and the agent its marks compare with.
    points: tuple[Point, ...] = ()
    competence_module: str = "reach"
    baseline: str = DEFAULT_BASELINE
    # The learner preset every agent runs with (`agents.LearnerPreset`): `original` changes
    # nothing; another one sets the networks, and its batch and updates per episode must be
    # the budget's.
    learner: str = agent_registry.ORIGINAL_LEARNER.name
    primary: PrimaryMeasure | None = None  # the pre-registered comparison, if it has one
    # How the seeds are vmapped: one cell per group (default: all seeds in one cell). XLA's
    # floats depend on the vmapped width, so a protocol whose records were made in groups
    # declares them, and rerunning it gives the same bits on the same CPU kind. In no trial id.
    seed_groups: tuple[tuple[int, ...], ...] = ()
    # The physics backend of its Fetch tasks (`tasks.physics.BACKENDS`); None: each task's own
    # (MJX). Part of every trial's identity where it is not MJX.
    backend: str | None = None
    # Whether every self-evaluating agent's competence window is `scaled_window` of the budget
    # (False: each agent's own, the paper's l = 300).
    scale_window: bool = False

    def __post_init__(self):
        grouped = [s for g in self.seed_groups for s in g]
        if self.seed_groups and sorted(grouped) != sorted(self.seeds):
            raise UserError(f"protocol {self.name!r}: its seed groups {self.seed_groups} do not "
                             f"split its seeds {self.seeds} (each seed in exactly one group)")
        if self.points:  # a study's tasks are its points' (a task in both series runs once)
            object.__setattr__(self, "tasks", tuple(dict.fromkeys(p.task_id for p in self.points)))
        check_learner_budget(agent_registry.learner_preset(self.learner), self.train, self.name)
        if self.primary is not None:
            for task in self.tasks:
                missing = set(self.primary.modules) - set(tasks.task_config(task).module_names)
                if missing:
                    raise UserError(f"protocol {self.name!r}: its primary measure names modules "
                                     f"{sorted(missing)} that {task} does not have")
            if self.primary.since_fault and self.perturbation is None:
                raise UserError(f"protocol {self.name!r}: its primary measure counts from a "
                                 "fault, and it has no perturbation")

    @property
    def fault_env_steps(self) -> int:
        """Training env steps per seed before its sensory fault starts (0: no fault)."""
        if self.perturbation is None:
            return 0
        return (self.perturbation.after_epochs * self.train.cycles_per_epoch * self.train.n_envs
                * tasks.task_config(self.tasks[0]).episode_length)

    @property
    def backends(self) -> tuple[str, ...]:
        """The physics backends its tasks run on (`jax` for the pure-JAX stand-in)."""
        configs = (tasks.task_config(t, None if _standin(t) else self.backend)
                   for t in self.tasks)
        return tuple(dict.fromkeys(getattr(c, "backend", "jax") for c in configs))

    @property
    def study(self) -> str | None:
        """The scaling study's short name (`reduced` for `scaling-reduced`), None otherwise."""
        return self.name.removeprefix(STUDY_PREFIX) if self.points else None

    def cells(self, tasks: tuple[str, ...] | None = None, agents: tuple[str, ...] | None = None,
              seeds: tuple[int, ...] | None = None, backend: str | None = None,
              **budget) -> list["CellSpec"]:
        """One cell per (task, agent, seed group), narrowed to `tasks`/`agents`/`seeds` when
        given; a cell's seeds run vmapped in one program. Given seeds are split by the
        protocol's `seed_groups` (a seed in none forms one more cell with the other such seeds).
        Budget fields given in `budget` override the protocol's: such a run is not the protocol
        any more and is named `<protocol>-custom-<budget hash>`, so it never shares a
        leaderboard row (a bad override raises TrainConfig's ValueError). `backend` runs the
        cells on another physics backend than the protocol's: other trials, and other rows."""
        train = dataclasses.replace(self.train, **budget) if budget else self.train
        name = custom_name(self, train) if budget else self.name
        backend = backend or self.backend
        return [CellSpec(t, a, group, train, name, self.version, self.perturbation, self.learner,
                         backend, self.window(t, a, train))
                for t in (tasks or self.tasks) for a in (agents or self.agents)
                for group in self.vmapped(self.seeds if seeds is None else tuple(seeds))]

    def window(self, task_id: str, agent: str, train: TrainConfig | None = None) -> int | None:
        """The competence window this protocol gives `agent` on `task_id` (None: the agent's
        own): `scaled_window` where it scales windows and the agent self-evaluates."""
        p_eval = agent_registry.get(agent).self_eval_p
        if not self.scale_window or p_eval == 0:
            return None
        return scaled_window(train or self.train, len(tasks.task_config(task_id).modules), p_eval)

    def vmapped(self, seeds: tuple[int, ...]) -> list[tuple[int, ...]]:
        """`seeds` as the cells that vmap them: one per seed group that has any of them, in the
        groups' order, each with its seeds ascending. A cell's id hashes its seeds in order, so
        sorting them makes `--seeds 3 1` and `--seeds 1 3` one cell (one checkpoint), and lets
        the store's seeds rebuild any cell (render)."""
        ordered = sorted(seeds)
        groups = [tuple(s for s in ordered if s in g) for g in self.seed_groups]
        rest = tuple(s for s in ordered if not any(s in g for g in self.seed_groups))
        return [g for g in (*groups, rest) if g] or [()]  # no seeds: CellSpec says so


def _standin(task_id: str) -> bool:
    return not isinstance(tasks.task_config(task_id), tasks.TaskConfig)


def check_learner_budget(preset, train: TrainConfig, protocol: str) -> None:
    """A protocol that declares a preset gives its batch and its updates per episode."""
    if preset.batch_size is not None and train.batch_size != preset.batch_size:
        raise UserError(f"protocol {protocol!r}: learner preset {preset.name!r} needs batch_size "
                         f"{preset.batch_size}, the budget has {train.batch_size}")
    per_episode = train.n_updates / train.n_envs
    if preset.updates_per_episode is not None and per_episode != preset.updates_per_episode:
        raise UserError(f"protocol {protocol!r}: learner preset {preset.name!r} needs "
                         f"{preset.updates_per_episode} updates per episode, the budget has "
                         f"{train.n_updates} per {train.n_envs} episodes ({per_episode:g})")


@dataclasses.dataclass(frozen=True)
class CellSpec:
    """One (task, agent) cell and one seed group, its seeds vmapped into one program."""

    task_id: str
    agent_name: str
    seeds: tuple[int, ...]
    train: TrainConfig
    protocol: str
    protocol_version: int = 1
    perturbation: SensorPerturbation | None = None
    learner: str = agent_registry.ORIGINAL_LEARNER.name  # the protocol's learner preset
    backend: str | None = None  # the physics backend (None: the task's own)
    window: int | None = None  # the selector's competence window (None: the agent's own)

    def __post_init__(self):
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        if self.backend == getattr(tasks.task_config(self.task_id), "backend", None):
            object.__setattr__(self, "backend", None)  # one cell, however it is asked for
        validate_cell(self)

    @property
    def task_config(self):
        """The task's config on the cell's backend."""
        return tasks.task_config(self.task_id, self.backend)

    def make_env(self):
        return tasks.make(self.task_config)

    @property
    def agent(self) -> agent_registry.Agent:
        """The registered agent under the cell's learner preset: what the cell trains."""
        agent = agent_registry.learner_preset(self.learner).apply(
            agent_registry.get(self.agent_name))
        return agent if self.window is None else agent.with_window(self.window)


QUICK_AGENTS = ("curious", "muvfa-random", "her-flat", "inverse-competence")
DEVELOP_AGENTS = ("curious", "muvfa-random", "her-flat")
ALLOCATION_AGENTS = ("curious", "muvfa-random", "inverse-competence")  # the selecting ones
PERTURBATION_AGENTS = ("curious", "muvfa-random")


def scaling_study(name: str, version: int, description: str, points: tuple[Point, ...],
                  agents: tuple[str, ...], seeds: tuple[int, ...], train: TrainConfig,
                  **kwargs) -> Protocol:
    """The protocol `scaling-<name>`: one cell per distinct task of its points and agent."""
    return Protocol(STUDY_PREFIX + name, version, description, (), agents, seeds, train,
                    points=points, **kwargs)


SMOKE_POINTS = (Point(DISTRACTORS, 2, "PointPush-Standin-2A-v1"),
                Point(DISTRACTORS, 3, "PointPush-Standin-v1"),
                Point(ACHIEVABLE, 1, "PointPush-Standin-1A-v1"),
                Point(ACHIEVABLE, 2, "PointPush-Standin-2A-v1"))
COMPARED = ("curious", DEFAULT_BASELINE)  # the scaling studies' agents


def _studies() -> list[Protocol]:
    return [
        scaling_study("smoke", 1, "stand-in, 1-3 modules, smoke budget (tests/CI only)",
                      SMOKE_POINTS, COMPARED, (0, 1), BUDGETS["smoke"]),
        scaling_study("reduced", 3, "Reach + 0/7/15 distractors (1-16 modules) and 1/4/10 "
                      "achievable modules, 5 seeds, quick's budget",
                      tuple(distractor_point(d, "1A") for d in (0, 7, 15))
                      + tuple(achievable_point(n) for n in (1, 4, 10)),
                      COMPARED, tuple(range(5)), BUDGETS["scaling-reduced"]),
        # Pre-registered before its first cell ran (notes/2026-12-18-scaling-allocation.md):
        # primary measure Reach's env steps to 0.9 eval success per seed (censored at 640k) at
        # N = 2, 4, 8, 16; test one-tailed exact Mann-Whitney U, curious earlier than
        # muvfa-random, at alpha 0.01 / 4 = 0.0025 per point (Bonferroni over the 4 points; at
        # N = 1 the two agents are the same program, reported, not tested); one look, once all
        # 10 cells have finished. Secondary: each agent's growth exponent of the median time
        # in N with a bootstrap CI, the ratio of medians, final success and AUC.
        scaling_study("allocation", 1, "Reach + 0/1/3/7/15 distractors (1-16 modules) at "
                      "allocation's budget in 40 short epochs, 10 seeds: time to 0.9 against N",
                      tuple(distractor_point(d, "1A") for d in (0, 1, 3, 7, 15)),
                      COMPARED, tuple(range(10)), BUDGETS["scaling-allocation"],
                      primary=PrimaryMeasure(("reach",), 0.9, "curious", DEFAULT_BASELINE)),
        scaling_study("full", 2, "both series to 16 / 13 modules, 10 seeds, paper budget",
                      tuple(distractor_point(d) for d in range(13))
                      + tuple(achievable_point(n) for n in range(1, 14)),
                      COMPARED, tuple(range(10)), BUDGETS["paper"], chunk_epochs=10),
    ]


def _protocols() -> dict[str, Protocol]:
    # Resolved when asked, so late registrations count.
    every_agent = tuple(agent_registry.list_agents())
    users = tuple(a for a in every_agent if a not in agent_registry.SHIPPED)
    quick_agents = QUICK_AGENTS + users
    allocation_agents = ALLOCATION_AGENTS + users
    return {
        "smoke": Protocol("smoke", 1, "CI: stand-in task, every agent, tiny budget",
                          (STANDIN_TASK,), every_agent, (0, 1), BUDGETS["smoke"]),
        # The four reference agents and every user agent (plug-ins); other shipped agents
        # (curious-td3) join with `--agent NAME`.
        "quick": Protocol("quick", 3, "a CPU user's first run: the 4-module task, and Reach among "
                          "15 distractors (16 modules), 5 seeds",
                          (tasks.fetch_id("1A15D"), tasks.fetch_id("4M")), quick_agents,
                          tuple(range(5)), BUDGETS["quick"]),
        # The agents that select modules, and every user agent, on Reach among 15 distractors
        # with enough self-evaluations per module and epoch for LP to act before uniform
        # selection has learned Reach (finding 2). Flat HER selects nothing: quick has it.
        # v1 (MJX, seeds 0-9 as two 5-seed cells; leaderboard/allocation/) was looked at twice
        # (docs/results.md): v2 replicates it once.
        # v2: v1's task and budget on the C backend, fresh seeds 10-19, as two 5-seed cells.
        # Pre-registered before its first cell ran (notes/2026-12-22-allocation-v2.md): primary
        # measure Reach's env steps until its eval success first reaches 0.9, per seed,
        # censored at 640 000; curious earlier than muvfa-random by the one-tailed exact
        # Mann-Whitney U test at alpha 0.01; one look, once both agents' 10 seeds have finished.
        "allocation": Protocol("allocation", 2, "module selection on a CPU: Reach among 15 "
                               "distractors, quick's updates with 8x its rollouts (8 "
                               "self-evaluations per module and epoch), 10 fresh seeds, on "
                               "MuJoCo's C engine",
                               (tasks.fetch_id("1A15D"),), allocation_agents,
                               tuple(range(10, 20)), BUDGETS["allocation"],
                               seed_groups=(tuple(range(10, 15)), tuple(range(15, 20))),
                               backend="c",
                               primary=PrimaryMeasure(("reach",), 0.9, "curious",
                                                      DEFAULT_BASELINE, alpha=0.01)),
        # Cube modules on a CPU: the paper's task 4M (Reach, Push, Pick&Place, Stack; 2 cubes)
        # with the small learner preset on the C backend, the LP window scaled to the budget.
        # v1 (R2P4D; `retired_protocols`) learned no cube module. Pre-registered before its
        # first cell ran (notes/2026-12-22-develop-v2.md): primary measure the env steps until
        # push0's eval success first reaches 0.5, per seed, censored at the budget; curious
        # earlier than muvfa-random by the one-tailed exact Mann-Whitney U test at alpha 0.01;
        # one look, once all 10 seeds of both agents have finished.
        "develop": Protocol("develop", 2, "cube modules on a CPU: the paper's task (Reach, "
                            "Push, Pick&Place, Stack of 2 cubes) with the small learner on "
                            "MuJoCo's C engine, the LP window scaled to the budget, 10 seeds",
                            (tasks.fetch_id("4M"),), DEVELOP_AGENTS + users,
                            tuple(range(10)), BUDGETS["develop"], chunk_epochs=4,
                            learner=agent_registry.SMALL_LEARNER.name,
                            primary=PrimaryMeasure(("push0",), 0.5, "curious",
                                                   "muvfa-random", alpha=0.01),
                            seed_groups=tuple((s, s + 1) for s in range(0, 10, 2)),
                            backend="c", scale_window=True),
        # Finding 5 on a CPU: Reach among 15 distractors on the C backend; once Reach is
        # mastered, the agent perceives its gripper 10 cm off in x and y (14 cm, far past
        # Reach's 5 cm tolerance) for the rest of the run. Pre-registered before its first
        # cell ran (notes/2026-12-22-perturbation.md): primary measure Reach's env steps from
        # the fault until its eval success through the faulty sensor first reaches 0.9, per
        # seed, censored at the budget; curious earlier than muvfa-random by the one-tailed
        # exact Mann-Whitney U test at alpha 0.01; one look, once both agents' 10 seeds have
        # finished. Seeds 0-9 as two 5-seed cells; every checkpoint holds 2.3 GB of replay, so
        # a chunk is 8 epochs.
        "perturbation": Protocol("perturbation", 1, "finding 5 on a CPU: Reach among 15 "
                                 "distractors on MuJoCo's C engine, its gripper sensor 14 cm "
                                 "off once Reach is mastered; time to recover, 10 seeds",
                                 (tasks.fetch_id("1A15D"),), PERTURBATION_AGENTS + users,
                                 tuple(range(10)), BUDGETS["perturbation"], chunk_epochs=8,
                                 perturbation=SensorPerturbation("reach", 24, (0.1, 0.1, 0.0)),
                                 seed_groups=(tuple(range(5)), tuple(range(5, 10))),
                                 backend="c",
                                 primary=PrimaryMeasure(("reach",), 0.9, "curious",
                                                        DEFAULT_BASELINE, alpha=0.01,
                                                        since_fault=True)),
        # Sizes develop v2 (notes/2026-12-22-develop-pilot.md): seeds never confirmatory, the
        # LP window scaled to the budget, on the C backend. Exploratory: no primary measure.
        "develop-pilot": Protocol("develop-pilot", 1, "sizing develop v2: develop's task and "
                                  "learner on MuJoCo's C engine with the LP window scaled to "
                                  "the budget; seeds 100-103, exploratory",
                                  (tasks.fetch_id("R2P4D"),), ("curious", "muvfa-random"),
                                  (100, 101, 102, 103), BUDGETS["develop-pilot"],
                                  chunk_epochs=4, learner=agent_registry.SMALL_LEARNER.name,
                                  seed_groups=((100, 101), (102, 103)), backend="c",
                                  scale_window=True),
        # One module alone (learnability runs through the runner into a store): is
        # it learnable at this budget, and at what cost (`curious-bench learnability`)?
        "learnability": Protocol("learnability", 1, "one cube module alone at the original's "
                                 "learner budget (batch 4 864): Push, and Pick&Place with half "
                                 "its goals on the table; 2 seeds",
                                 (tasks.fetch_id("Push0"), tasks.fetch_id("PickPlace0T50")),
                                 ("muvfa-random",), (0, 1), BUDGETS["learnability"]),
        "learnability-small": Protocol("learnability-small", 1, "Push alone with the small "
                                       "learner preset, 3 seeds", (tasks.fetch_id("Push0"),),
                                       ("muvfa-random",), (0, 1, 2), BUDGETS["learnability-small"],
                                       learner=agent_registry.SMALL_LEARNER.name),
        "paper": Protocol("paper", 3, "SPEC §3: 10 seeds at the original budget (GPU/cluster)",
                          (tasks.fetch_id("4M"), tasks.fetch_id("4M4D")), every_agent,
                          tuple(range(10)), BUDGETS["paper"], chunk_epochs=10),
        # Finding 5 (the original perturbed one module's outcome observations at epoch 250):
        # after 250 epochs the agent perceives cube 0 (Push, Pick&Place and Stack's cube) 10 cm
        # off in x and y; its Fig. 2 records then show whether selection re-focuses on it.
        "paper-perturbation": Protocol(
            "paper-perturbation", 1, "the paper protocol on 4M with a sensory fault on cube 0 "
            "after 250 of 316 epochs (finding 5; GPU/cluster)", (tasks.fetch_id("4M"),),
            every_agent, tuple(range(10)), BUDGETS["paper"], chunk_epochs=10,
            perturbation=SensorPerturbation("push0", 250, (0.1, 0.1, 0.0))),
        **{p.name: p for p in _studies()},
    }


def retired_protocols() -> tuple[Protocol, ...]:
    """Earlier versions of protocols whose records are committed, defined as they ran: their
    trial ids stay reproducible and their leaderboards keep their primary measures. None of
    them runs (`curious-bench run` takes a protocol's current version)."""
    return (
        Protocol("allocation", 1, "module selection on a CPU: Reach among 15 distractors, "
                 "quick's updates with 8x its rollouts (8 self-evaluations per module and "
                 "epoch), 10 seeds", (tasks.fetch_id("1A15D"),), ALLOCATION_AGENTS,
                 tuple(range(10)), BUDGETS["allocation"],
                 seed_groups=(tuple(range(5)), tuple(range(5, 10)))),
        # Pre-registered before its first cell ran (notes/2026-12-18-develop.md); seeds
        # vmapped 4, 4 and 2, as its records were made.
        Protocol("develop", 1, "cube modules on a CPU: Reach, Push of 2 cubes and 4 "
                 "distractors with the small learner, 10 seeds", (tasks.fetch_id("R2P4D"),),
                 DEVELOP_AGENTS, tuple(range(10)), BUDGETS["develop-v1"], chunk_epochs=2,
                 learner=agent_registry.SMALL_LEARNER.name,
                 primary=PrimaryMeasure(("push0", "push1"), 0.5, "curious", "muvfa-random",
                                        alpha=0.01),
                 seed_groups=((0, 1, 2, 3), (4, 5, 6, 7), (8, 9))),
    )


def list_protocols() -> list[str]:
    return list(_protocols())


def get_protocol(name: str, version: int | None = None) -> Protocol:
    """A registered protocol.

    Args:
        name: its name (`curious-bench list`).
        version: None for its current version, or an earlier one whose records are committed.

    Raises:
        UserError: no such protocol, or no such version of it (the message lists its versions).
    """
    current = lookup("protocol", name, _protocols())
    if version is None or version == current.version:
        return current
    versions = {p.version: p for p in retired_protocols() if p.name == name}
    if version not in versions:
        known = ", ".join(f"v{v}" for v in sorted([*versions, current.version]))
        raise UserError(f"protocol {name!r} has no version {version}; its versions: {known}")
    return versions[version]


def validate_cell(cell: CellSpec) -> None:
    """Clear one-line errors for what would otherwise fail deep inside a compile."""
    config = cell.task_config  # a UserError naming the registered tasks or backends
    agent_registry.get(cell.agent_name)  # raises ValueError naming the registered agents
    agent_registry.learner_preset(cell.learner)  # likewise for the learner presets
    if not cell.seeds:
        raise UserError("a cell needs at least one seed (got zero seeds)")
    if len(set(cell.seeds)) != len(cell.seeds):
        raise UserError(f"seeds must be distinct, got {cell.seeds}")
    achievable = sum(m.achievable for m in config.modules)
    if cell.train.n_eval < achievable:  # else some module is never evaluated: no final success
        raise UserError(f"n_eval ({cell.train.n_eval}) is smaller than the number of achievable "
                         f"modules of {cell.task_id} ({achievable}): every module needs an "
                         "evaluation rollout per epoch")
    if cell.perturbation is not None:
        cell.perturbation.module_index(config.module_names)
        if cell.perturbation.after_epochs >= cell.train.n_epochs:
            raise UserError(f"the perturbation starts after {cell.perturbation.after_epochs} "
                            f"epochs, but the run has only {cell.train.n_epochs}")
    transitions = cell.train.buffer_episodes * config.episode_length
    if cell.train.batch_size > transitions:
        raise UserError(f"batch_size ({cell.train.batch_size}) is larger than the replay buffer "
                         f"({cell.train.buffer_episodes} episodes = {transitions} transitions)")


IDENTITY_VERSION = identity.IDENTITY_VERSION


def jsonable(x: Any) -> Any:
    """A config (dataclasses, enums, tuples, numpy values) as JSON-ready data, each dataclass
    with its type's name and only the fields in its identity (`core.identity`)."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {"_type": identity.type_name(x),
                **{identity.stored_name(f): jsonable(getattr(x, f.name))
                   for f in dataclasses.fields(x) if identity.in_identity(x, f)}}
    if isinstance(x, enum.Enum):
        return x.name
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if hasattr(x, "tolist"):  # numpy scalars and arrays
        return x.tolist()
    return x


LEARNER_KEY = "learner_preset"  # a resolved config's learner preset, where not `original`


def learner_of(config: dict) -> str:
    """The learner preset a stored resolved config ran with."""
    return config.get(LEARNER_KEY, agent_registry.ORIGINAL_LEARNER.name)


def window_of(config: dict, agent: str) -> int | None:
    """The competence window a stored resolved config gave its selector, where it is not the
    registered agent's own (`CellSpec.window`)."""
    stored = config.get("agent", {}).get("selector", {}).get("window")
    own = getattr(agent_registry.get(agent).selector, "window", None)
    return None if stored is None or stored == own else int(stored)


def backend_of(config: dict) -> str:
    """The physics backend a stored resolved config ran on: `mjx` or `c` for a Fetch task,
    `jax` for the pure-JAX stand-in."""
    task = config.get("task", {}).get("config", {})
    if not isinstance(task, dict):  # a legacy record's repr (tools/import_legacy_records.py)
        return "mjx"
    if task.get("_type") == "StandinConfig":
        return "jax"
    return task.get("backend", "mjx")  # every record without one ran on MJX


def resolved_config(cell: CellSpec, seed: int | None = None) -> dict:
    """Everything a trial's result depends on, JSON-ready (stored with every trial)."""
    out = {
        "task": {"id": cell.task_id, "config": jsonable(cell.task_config)},
        "agent": jsonable(cell.agent.to_dict()),
        "train": jsonable(cell.train),
        "protocol": {"name": cell.protocol, "version": cell.protocol_version},
    }
    if cell.perturbation is not None:  # only when set: unperturbed trials keep their ids
        out["perturbation"] = jsonable(cell.perturbation)
    if cell.learner != agent_registry.ORIGINAL_LEARNER.name:  # likewise
        out[LEARNER_KEY] = cell.learner
    if seed is not None:
        out["seed"] = int(seed)
    return out


def digest(obj: Any) -> str:
    """The 16-hex-digit SHA-256 of a JSON-ready object (keys sorted): trial and cell ids."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def budget_digest(train: TrainConfig | dict) -> str:
    """A short hash of a budget (a `TrainConfig`, or its JSON form from a stored config): tells
    apart runs under one protocol name with different budgets."""
    return digest(train if isinstance(train, dict) else jsonable(train))[:8]


def custom_name(protocol: Protocol, train: TrainConfig) -> str:
    """The protocol name of a run with an overridden budget: `<protocol>-custom-<budget hash>`,
    so runs with different budgets never share a leaderboard row."""
    return f"{protocol.name}-custom-{budget_digest(train)}"


def trial_id(cell: CellSpec, seed: int) -> str:
    """A hash of the trial's fully resolved config (task, agent, budget, seed, protocol version)."""
    if seed not in cell.seeds:
        raise ValueError(f"seed {seed} is not one of the cell's seeds {cell.seeds}")
    return digest(resolved_config(cell, seed))


def cell_id(cell: CellSpec) -> str:
    """A hash over the cell's config and all its seeds (names its checkpoint directory)."""
    return digest({**resolved_config(cell), "seeds": list(cell.seeds)})


def single_cell(task_id: str, agent_name: str, seeds: tuple[int, ...],
                protocol: str = "smoke", **budget: int) -> CellSpec:
    """A one-off cell on a protocol's budget, with fields of the budget overridden (its seeds
    must be one of the protocol's seed groups, or a part of one)."""
    cells = get_protocol(protocol).cells((task_id,), (agent_name,), tuple(seeds), **budget)
    if len(cells) != 1:
        raise UserError(f"seeds {tuple(seeds)} span {len(cells)} of protocol {protocol!r}'s "
                         f"seed groups: one cell vmaps one group")
    return cells[0]
