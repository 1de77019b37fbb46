"""Protocols as versioned data, and the identity of a trial.

A `Protocol` fixes everything that makes two results comparable: task ids, agents, seeds and the
budget (a `baselines.train.TrainConfig`: episodes and updates per epoch, epochs, evaluation
rollouts, batch and buffer sizes). Change what a protocol means and you bump its `version`, so
old store rows are never mistaken for new ones: a trial's id hashes the fully resolved config.

    smoke  CI, about a minute: the pure-JAX stand-in task, tiny budget
    quick  a CPU user's hour: the 4-module task with and without distractors
    paper  SPEC §3: 10 seeds at the original budget (GPU or cluster)
"""

from __future__ import annotations

from curious_bench.errors import UserError
import dataclasses
import enum
import hashlib
import json
from typing import Any

from curious_bench import tasks
from curious_bench.baselines import agents as agent_registry
from curious_bench.baselines.train import TrainConfig

STANDIN_TASK = "PointPush-Standin-v1"

# Budgets in one place. `quick` is a placeholder until the lead measures throughput.
BUDGETS: dict[str, TrainConfig] = {
    "smoke": TrainConfig(n_envs=2, n_epochs=2, cycles_per_epoch=2, n_updates=2, batch_size=16,
                         buffer_episodes=8, n_eval=4),
    # Sized on this 2-core CPU (see the README): 20 000 env steps and 2 000 updates per seed.
    "quick": TrainConfig(n_envs=4, n_epochs=20, cycles_per_epoch=5, n_updates=20,
                         batch_size=128, buffer_episodes=1_000, n_eval=20),
    # The reduced scaling study: 10 cells of 2 seeds with 10 000 env steps per seed.
    "scaling-reduced": TrainConfig(n_envs=4, n_epochs=10, cycles_per_epoch=5, n_updates=20,
                                   batch_size=128, buffer_episodes=1_000, n_eval=20),
    # SPEC §2/§3: 19 workers x 2 rollouts x 25 cycles = 950 episodes and 25 x 100 = 2 500
    # updates per epoch, 316 epochs, 95 evaluation rollouts, batch 256, 1e6 transitions.
    "paper": TrainConfig(n_envs=38, n_epochs=316, cycles_per_epoch=25, n_updates=100,
                         batch_size=256, buffer_episodes=20_000, n_eval=95),
}


@dataclasses.dataclass(frozen=True)
class Protocol:
    name: str
    version: int
    description: str
    tasks: tuple[str, ...]
    agents: tuple[str, ...]
    seeds: tuple[int, ...]
    train: TrainConfig
    chunk_epochs: int = 1  # epochs per jitted call: checkpoints in between (not in any id)

    def cells(self) -> list["CellSpec"]:
        """One cell per (task, agent); the cell's seeds run vmapped in one program."""
        return [CellSpec(t, a, self.seeds, self.train, self.name, self.version)
                for t in self.tasks for a in self.agents]


@dataclasses.dataclass(frozen=True)
class CellSpec:
    """One (task, agent) cell whose seeds are vmapped into one program."""

    task_id: str
    agent_name: str
    seeds: tuple[int, ...]
    train: TrainConfig
    protocol: str
    protocol_version: int = 1

    def __post_init__(self):
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        validate_cell(self)


def _protocols() -> dict[str, Protocol]:
    every_agent = tuple(agent_registry.list_agents())  # resolved when asked: late registrations count
    return {
        "smoke": Protocol("smoke", 1, "CI, about a minute: stand-in task, every agent, tiny budget",
                          (STANDIN_TASK,), every_agent, (0, 1), BUDGETS["smoke"]),
        "quick": Protocol("quick", 2, "a CPU user's hour: 4 modules with and without distractors",
                          (tasks.fetch_id("4M"), tasks.fetch_id("4M2D")), every_agent, (0, 1, 2),
                          BUDGETS["quick"]),
        "paper": Protocol("paper", 2, "SPEC §3: 10 seeds at the original budget (GPU/cluster)",
                          (tasks.fetch_id("4M"), tasks.fetch_id("4M4D")), every_agent,
                          tuple(range(10)), BUDGETS["paper"], chunk_epochs=10),
    }


def list_protocols() -> list[str]:
    return list(_protocols())


def get_protocol(name: str) -> Protocol:
    protocols = _protocols()
    if name not in protocols:
        raise UserError(f"unknown protocol {name!r}; protocols: {', '.join(protocols)}")
    return protocols[name]


def validate_cell(cell: CellSpec) -> None:
    """Clear one-line errors for what would otherwise fail deep inside a compile."""
    if cell.task_id not in tasks.list_tasks():
        raise UserError(f"unknown task {cell.task_id!r}; registered tasks: "
                         f"{', '.join(tasks.list_tasks())}")
    agent_registry.get(cell.agent_name)  # raises ValueError naming the registered agents
    if not cell.seeds:
        raise UserError("a cell needs at least one seed (got zero seeds)")
    if len(set(cell.seeds)) != len(cell.seeds):
        raise UserError(f"seeds must be distinct, got {cell.seeds}")
    achievable = sum(m.achievable for m in tasks.task_config(cell.task_id).modules)
    if cell.train.n_eval < achievable:  # else some module is never evaluated: no final success
        raise UserError(f"n_eval ({cell.train.n_eval}) is smaller than the number of achievable "
                         f"modules of {cell.task_id} ({achievable}): every module needs an "
                         "evaluation rollout per epoch")
    transitions = cell.train.buffer_episodes * tasks.task_config(cell.task_id).episode_length
    if cell.train.batch_size > transitions:
        raise UserError(f"batch_size ({cell.train.batch_size}) is larger than the replay buffer "
                         f"({cell.train.buffer_episodes} episodes = {transitions} transitions)")


def _jsonable(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {"_type": type(x).__name__,
                **{f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}}
    if isinstance(x, enum.Enum):
        return x.name
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):  # numpy scalars and arrays
        return x.tolist()
    return x


def resolved_config(cell: CellSpec, seed: int | None = None) -> dict:
    """Everything a trial's result depends on, JSON-ready (stored with every trial)."""
    out = {
        "task": {"id": cell.task_id, "config": _jsonable(tasks.task_config(cell.task_id))},
        "agent": _jsonable(agent_registry.get(cell.agent_name).to_dict()),
        "train": _jsonable(cell.train),
        "protocol": {"name": cell.protocol, "version": cell.protocol_version},
    }
    if seed is not None:
        out["seed"] = int(seed)
    return out


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def budget_digest(train: TrainConfig | dict) -> str:
    """A short hash of a budget (a `TrainConfig`, or its JSON form from a stored config): tells
    apart runs under one protocol name with different budgets."""
    return _digest(train if isinstance(train, dict) else _jsonable(train))[:8]


def custom_name(protocol: Protocol, train: TrainConfig) -> str:
    """The protocol name of a run with an overridden budget: `<protocol>-custom-<budget hash>`,
    so runs with different budgets never share a leaderboard row."""
    return f"{protocol.name}-custom-{budget_digest(train)}"


def trial_id(cell: CellSpec, seed: int) -> str:
    """A hash of the trial's fully resolved config (task, agent, budget, seed, protocol version)."""
    if seed not in cell.seeds:
        raise ValueError(f"seed {seed} is not one of the cell's seeds {cell.seeds}")
    return _digest(resolved_config(cell, seed))


def cell_id(cell: CellSpec) -> str:
    """A hash over the cell's config and all its seeds (names its checkpoint directory)."""
    return _digest({**resolved_config(cell), "seeds": list(cell.seeds)})


def single_cell(task_id: str, agent_name: str, seeds: tuple[int, ...],
                protocol: str = "smoke", **budget: int) -> CellSpec:
    """A one-off cell on a protocol's budget, with fields of the budget overridden."""
    base = get_protocol(protocol)
    if not budget:
        return CellSpec(task_id, agent_name, tuple(seeds), base.train, base.name, base.version)
    # An overridden budget is not the protocol any more: keep it out of the protocol's tables.
    train = dataclasses.replace(base.train, **budget)
    return CellSpec(task_id, agent_name, tuple(seeds), train, custom_name(base, train),
                    base.version)
