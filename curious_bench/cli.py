"""The `curious-bench` command line (tyro subcommands): run, leaderboard, scaling, list, render.

Every bad input (a `curious_bench.errors.UserError`) exits with status 2 and one line on stderr:
`curious-bench: error: <reason>`. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import pathlib
import sys
from typing import Literal

from curious_bench.errors import UserError
from curious_bench.runtime import enable_compile_cache

DEFAULT_STORE = "results/results.sqlite"
DEFAULT_WORK_DIR = "results"


class CliError(UserError):
    """A bad input: reported as one line, exit status 2."""


def _check_dir_writable(path: pathlib.Path, what: str) -> None:
    from curious_bench import leaderboard  # imports matplotlib: only when a command needs it

    leaderboard.check_writable(path, what)


def check_at_least(minimum: float, **flags) -> None:
    """A one-line error naming the first flag (given, i.e. not None) below `minimum`, before
    anything is created."""
    for name, value in flags.items():
        if value is not None and value < minimum:
            raise CliError(f"--{name.replace('_', '-')} must be >= {minimum:g}, got {value:g}")


def select_cells(protocol: str, tasks: tuple[str, ...] | None, agents: tuple[str, ...] | None,
                 seeds: tuple[int, ...] | None, n_seeds: int | None, budget: dict):
    """The protocol's cells, narrowed to the given tasks/agents/seeds, budget fields overridden
    (an overridden budget runs under the protocol name `<protocol>-custom-<budget hash>`)."""
    from curious_bench import protocol as proto

    base = proto.get_protocol(protocol)
    if seeds is not None and n_seeds is not None:
        raise CliError("give --seeds or --n-seeds, not both")
    if n_seeds is not None:
        seeds = tuple(range(n_seeds))
    seeds = base.seeds if seeds is None else tuple(seeds)
    if not seeds:
        raise CliError("zero seeds: a run needs at least one seed")
    budget = {k: v for k, v in budget.items() if v is not None}
    try:
        return base.cells(tasks, agents, seeds, **budget)
    except UserError:  # a cell's own validation: already one line for the user
        raise
    except ValueError as e:  # TrainConfig's own rules (e.g. the buffer must hold one cycle)
        raise CliError(f"bad budget override: {e}") from None


def run(protocol: str = "quick", task: tuple[str, ...] | None = None,
        agent: tuple[str, ...] | None = None, seeds: tuple[int, ...] | None = None,
        n_seeds: int | None = None, store: str = DEFAULT_STORE, work_dir: str = DEFAULT_WORK_DIR,
        executor: Literal["local", "ray"] = "local", address: str | None = None,
        max_retries: int = 2, num_cpus: float = 1, num_gpus: float = 0,
        chunk_epochs: int | None = None, n_epochs: int | None = None,
        cycles_per_epoch: int | None = None, n_updates: int | None = None,
        n_envs: int | None = None, batch_size: int | None = None,
        buffer_episodes: int | None = None, n_eval: int | None = None,
        host_devices: int = 1) -> None:
    """Run a protocol (every task x agent x seed), or a part of it, into the results store.

    Finished trials already in the store are skipped; unfinished cells resume from their last
    checkpoint under WORK_DIR/checkpoints/.

    Args:
        protocol: quick (the default benchmark: about an hour of a 2-core CPU), allocation
            (module selection on Reach among 15 distractors, 10 seeds: about 22 minutes per
            agent), smoke (CI, a minute), paper (SPEC budget) or a scaling-* study.
        task: only these task ids (default: the protocol's).
        agent: only these agents, registered ones of any kind (default: the protocol's: every
            registered agent, or the reference agents and plug-ins for quick (four) and
            allocation (the three that select modules)).
        seeds: explicit seeds (default: the protocol's).
        n_seeds: seeds 0..n-1 instead of the protocol's.
        store: the SQLite results store (created if missing; a foreign file is refused).
        work_dir: checkpoints go under WORK_DIR/checkpoints/<cell id>/.
        executor: local (in this process) or ray (a Ray cluster; pip install 'curious-bench[ray]').
        address: the Ray cluster: auto (this machine joined it; the default), HOST:PORT, or
            local.
        max_retries: with ray: retries of a cell whose task raised or whose worker died.
        num_cpus: with ray: CPUs each cell reserves (XLA itself uses every core of its node).
        num_gpus: with ray: GPUs each cell reserves (a fraction shares a card).
        chunk_epochs: epochs per jitted call (checkpoints and progress between chunks; default:
            the protocol's, 10 for paper and 1 otherwise).
        n_epochs: override the protocol's epochs (the run is then "<protocol>-custom-<hash>").
        cycles_per_epoch: override cycles per epoch.
        n_updates: override DDPG updates per cycle.
        n_envs: override exploration rollouts per cycle.
        batch_size: override the minibatch size (must fit in the buffer's transitions).
        buffer_episodes: override the replay buffer size in episodes.
        n_eval: override evaluation rollouts per epoch.
        host_devices: with local: CPU devices XLA splits a cell's seeds over (1: one device, as
            every committed result; 2 on 2 cores trains 5 seeds about 1.4x faster, with other
            float rounding: the same trials, not the same bits, see README "Throughput").
    """
    from curious_bench import executors, runner, seed_sharding
    from curious_bench.store import Store

    budget = dict(n_epochs=n_epochs, cycles_per_epoch=cycles_per_epoch, n_updates=n_updates,
                  n_envs=n_envs, batch_size=batch_size, buffer_episodes=buffer_episodes,
                  n_eval=n_eval)
    check_at_least(1, chunk_epochs=chunk_epochs, host_devices=host_devices, **budget)
    check_at_least(0, max_retries=max_retries, num_cpus=num_cpus, num_gpus=num_gpus)
    if host_devices != 1 and executor != "local":
        raise CliError("--host-devices applies to the local executor")
    seed_sharding.request_host_devices(host_devices)
    cells = select_cells(protocol, task, agent, seeds, n_seeds, budget)
    if chunk_epochs is None:
        from curious_bench import protocol as proto

        chunk_epochs = proto.get_protocol(protocol).chunk_epochs
    pool = executors.get_executor(executor, address, max_retries=max_retries,
                                  num_cpus=num_cpus, num_gpus=num_gpus)
    _check_dir_writable(pathlib.Path(work_dir), "work directory")
    _check_dir_writable(pathlib.Path(store).parent, "the store's directory")
    enable_compile_cache()
    with Store(store) as db:
        runner.run_cells(cells, db, work_dir, pool, chunk_epochs=chunk_epochs)
        print(f"{db.count('trials')} trials, {db.count('epochs')} epoch records in {store}")


def leaderboard(store: str = DEFAULT_STORE, out_dir: str = "results/leaderboard",
                protocol: str | None = None, baseline: str = "muvfa-random",
                figures: bool = True, seeds: tuple[int, ...] | None = None) -> None:
    """Write leaderboard.md/.csv/.html, records.csv and figures/ from the results store.

    Args:
        store: the SQLite results store written by `run`.
        out_dir: the output directory (created if missing).
        protocol: only this protocol's trials (default: all).
        baseline: the agent that significance marks compare against.
        figures: draw learning curves and per-module curves (embedded in the HTML).
        seeds: only these seeds' trials (default: all), e.g. to test a replication apart.
    """
    from curious_bench import leaderboard as lb

    if not pathlib.Path(store).is_file():
        raise CliError(f"no results store at {store} (run `curious-bench run` first)")
    paths = lb.write(store, out_dir, protocol, baseline, with_figures=figures, seeds=seeds)
    for path in paths.values():
        print(path)


def scaling(study: str = "reduced", store: str | None = None, out: str | None = None,
            work_dir: str = DEFAULT_WORK_DIR, executor: Literal["local", "ray"] = "local",
            address: str | None = None, max_retries: int = 2, num_cpus: float = 1,
            num_gpus: float = 0) -> None:
    """The scaling study: results and cost against the number of modules, in two series
    (4 achievable modules + distractors; achievable modules from more cubes). Finished cells
    in the store are skipped; then the tables and figures are (re)written.

    Args:
        study: smoke (stand-in task, tests/CI only), reduced (this CPU) or full (paper budget).
        store: the SQLite results store (default: OUT/records.sqlite).
        out: the output directory (default: leaderboard/scaling/<study>/).
        work_dir: checkpoints go under WORK_DIR/checkpoints/<cell id>/ (on a cluster: a path
            every node can reach, so a retried cell resumes).
        executor: local (in this process) or ray (a Ray cluster; pip install 'curious-bench[ray]').
        address: the Ray cluster: auto (this machine joined it; the default), HOST:PORT, or
            local.
        max_retries: with ray: retries of a cell whose task raised or whose worker died.
        num_cpus: with ray: CPUs each cell reserves (XLA itself uses every core of its node).
        num_gpus: with ray: GPUs each cell reserves (a fraction shares a card).
    """
    from curious_bench import scaling as scaling_study

    spec = scaling_study.get_study(study)  # unknown study: one-line ValueError
    check_at_least(0, max_retries=max_retries, num_cpus=num_cpus, num_gpus=num_gpus)
    out_dir = pathlib.Path(out or pathlib.Path("leaderboard") / "scaling" / spec.study)
    _check_dir_writable(out_dir, "output directory")
    _check_dir_writable(pathlib.Path(work_dir), "work directory")
    enable_compile_cache()
    paths = scaling_study.main(study, store, str(out_dir), work_dir, executor, address,
                               max_retries, num_cpus, num_gpus,
                               command=f"curious-bench scaling --study {study}")
    for path in paths:
        print(path)


def list_() -> None:
    """Print the registered tasks, agents and protocols."""
    from curious_bench import protocol as proto
    from curious_bench import tasks
    from curious_bench.baselines import agents

    print("tasks:")
    for t in tasks.list_tasks():
        print(f"  {t}")
    print("agents:")
    for a in agents.list_agents():
        print(f"  {a}: {agents.get(a).description}")
    print("protocols:")
    for name in proto.list_protocols():
        p = proto.get_protocol(name)
        b = p.train
        print(f"  {name} (v{p.version}): {p.description}; tasks {', '.join(p.tasks)}; "
              f"{len(p.seeds)} seeds; {b.n_epochs} epochs x {b.cycles_per_epoch} cycles x "
              f"({b.n_envs} episodes, {b.n_updates} updates), batch {b.batch_size}, "
              f"{b.n_eval} eval rollouts")


def render(trial_id: str, out: str = "episode.gif", module: int = 0, store: str = DEFAULT_STORE,
           work_dir: str = DEFAULT_WORK_DIR, rollout_seed: int = 0) -> None:
    """Render a video of a trained policy (a trial's latest checkpoint) on one module.

    Args:
        trial_id: the trial (see records.csv or the store's trials table).
        out: the video file: .gif (Pillow) or .mp4 (needs ffmpeg).
        module: the module id the episode practises.
        store: the results store holding the trial.
        work_dir: the run's work directory (holding checkpoints/).
        rollout_seed: the PRNG seed of the rendered episode.
    """
    from curious_bench import render_policy

    _check_dir_writable(pathlib.Path(out).resolve().parent, "output directory")
    episode = render_policy.render_trial(store, work_dir, trial_id, module, out, rollout_seed)
    print(f"{out} ({len(episode.qpos)} frames; the episode "
          f"{'succeeded' if episode.success[-1] > 0 else 'did not succeed'})")


COMMANDS = {"run": run, "leaderboard": leaderboard, "scaling": scaling, "list": list_,
            "render": render}


def main(argv: list[str] | None = None) -> int:
    import tyro

    try:
        tyro.extras.subcommand_cli_from_dict(
            COMMANDS, prog="curious-bench", args=argv,
            description="curious_bench: every agent on every task under one protocol.")
    except UserError as e:  # bad input only: a bug (any other exception) shows its traceback
        reason = (str(e).splitlines() or [type(e).__name__])[0]
        print(f"curious-bench: error: {reason}", file=sys.stderr)
        return 2
    return 0


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
