"""The `curious-bench` command line (tyro subcommands): run, leaderboard, scaling,
learnability, compare, list, render.

Every bad input (a `curious_bench.core.errors.UserError`) exits with status 2 and one line on
stderr, `curious-bench: error: <reason>`. Ctrl-C (SIGINT) and SIGTERM stop a command with one line
(for `run`: what finished, what resumes, the command to rerun) and exit 130 / 143; what the
store had committed stays, and checkpoints resume. Anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

import contextlib
import dataclasses
import pathlib
import re
import shlex
import signal
import sys
import typing
from typing import Annotated, Callable, Literal

import tyro

from curious_bench import interrupts
from curious_bench.core.errors import UserError
from curious_bench.interrupts import Interrupted
from curious_bench.runtime import enable_compile_cache
from curious_bench.store import DEFAULT_STORE, DEFAULT_WORK_DIR


class CliError(UserError):
    """A bad input: reported as one line, exit status 2."""


def option(metavar: str, default: str):
    """An option whose None default stands for `default`: one default in --help, and a
    metavar that reads as what to type."""
    return tyro.conf.arg(metavar=metavar, help_behavior_hint=f"(default: {default})")


def _budget_overrides() -> type:
    """The `--n-envs`, `--n-epochs`, ... flags: one optional field per field of `TrainConfig`,
    built from TrainConfig itself (its help texts included), so the flags cannot drift from
    the budget. A given field overrides the protocol's; TrainConfig validates the result."""
    from curious_bench.baselines.train import TrainConfig

    hints = typing.get_type_hints(TrainConfig)
    return dataclasses.make_dataclass("BudgetOverrides", [
        (f.name, Annotated[hints[f.name] | None,
                           tyro.conf.arg(help=f"override: {f.metadata['help']}",
                                         metavar=_metavar(hints[f.name]),
                                         help_behavior_hint="(default: the protocol's)")],
         dataclasses.field(default=None)) for f in dataclasses.fields(TrainConfig)],
        frozen=True)


def _metavar(hint) -> str:
    return {int: "INT", float: "FLOAT", str: "STR"}.get(hint, "VALUE")


BudgetOverrides = _budget_overrides()


def given(overrides) -> dict:
    """The fields of a BudgetOverrides that were given."""
    return {k: v for k, v in dataclasses.asdict(overrides).items() if v is not None}


@dataclasses.dataclass(frozen=True)
class ExecutorOptions:
    """Where cells run: in this process, or on a Ray cluster."""

    executor: Literal["local", "ray"] = "local"
    """local (in this process) or ray (a Ray cluster; pip install 'curious-bench[ray]')."""
    address: Annotated[str | None, option("ADDRESS", "auto")] = None
    """the Ray cluster: auto (this machine joined it; the default), HOST:PORT, or local."""
    max_retries: int = 2
    """with ray: retries of a cell whose task raised or whose worker died."""
    num_cpus: float = 1
    """with ray: CPUs each cell reserves (XLA itself uses every core of its node)."""
    num_gpus: float = 0
    """with ray: GPUs each cell reserves (a fraction shares a card)."""

    def check(self) -> None:
        """A one-line error for a value below zero (tyro would box an error raised while it
        builds the options, so they are checked here, before anything is created)."""
        check_at_least(0, max_retries=self.max_retries, num_cpus=self.num_cpus,
                       num_gpus=self.num_gpus)

    def build(self):
        from curious_bench import executors

        return executors.get_executor(self.executor, self.address, max_retries=self.max_retries,
                                      num_cpus=self.num_cpus, num_gpus=self.num_gpus)


# The options groups appear in --help under their own titles, with their flags unprefixed.
Budget = Annotated[BudgetOverrides, tyro.conf.OmitArgPrefixes, tyro.conf.arg(name="budget")]
Executor = Annotated[ExecutorOptions, tyro.conf.OmitArgPrefixes, tyro.conf.arg(name="executor")]


def _check_dir_writable(path: pathlib.Path, what: str) -> None:
    from curious_bench.store import check_writable

    check_writable(path, what)


def check_at_least(minimum: float, **flags) -> None:
    """A one-line error naming the first flag (given, i.e. not None) below `minimum`, before
    anything is created."""
    for name, value in flags.items():
        if value is not None and value < minimum:
            raise CliError(f"--{name.replace('_', '-')} must be >= {minimum:g}, got {value:g}")


def select_cells(protocol: str, tasks: tuple[str, ...] | None, agents: tuple[str, ...] | None,
                 seeds: tuple[int, ...] | None, n_seeds: int | None, budget: dict,
                 backend: str | None = None):
    """The protocol's cells, narrowed to the given tasks/agents/seeds, budget fields overridden
    (an overridden budget runs under the protocol name `<protocol>-custom-<budget hash>`), on
    `backend` if given."""
    from curious_bench import protocol as proto

    base = proto.get_protocol(protocol)
    if seeds is not None and n_seeds is not None:
        raise CliError("give --seeds or --n-seeds, not both")
    if n_seeds is not None:
        seeds = tuple(range(n_seeds))
    seeds = base.seeds if seeds is None else tuple(seeds)
    return base.cells(tasks, agents, seeds, backend, **budget)  # TrainConfig checks the budget


def run(protocol: str = "allocation",
        task: Annotated[tuple[str, ...] | None, option("TASK [TASK ...]", "the protocol's")] = None,
        agent: Annotated[tuple[str, ...] | None,
                         option("AGENT [AGENT ...]", "the protocol's")] = None,
        seeds: Annotated[tuple[int, ...] | None,
                         option("SEED [SEED ...]", "the protocol's")] = None,
        n_seeds: Annotated[int | None, option("N", "the protocol's")] = None,
        store: str = DEFAULT_STORE, work_dir: str = DEFAULT_WORK_DIR,
        chunk_epochs: Annotated[int | None, option("N", "the protocol's")] = None,
        host_devices: int = 1,
        backend: Annotated[str | None, option("{mjx,c}", "the protocol's")] = None,
        budget: Budget = BudgetOverrides(), pool: Executor = ExecutorOptions()) -> None:
    """Run a protocol (every task x agent x seed), or a part of it, into the results store.

    Finished trials already in the store are skipped; unfinished cells resume from their last
    checkpoint under WORK_DIR/checkpoints/.

    Args:
        protocol: one of PROTOCOLS; allocation is the default benchmark (module selection on
            Reach among 15 distractors, 10 seeds, on MuJoCo's C engine). `curious-bench list`
            gives each one's tasks, agents, seeds and budget.
        task: only these task ids.
        agent: only these agents, registered ones of any kind (`curious-bench list` names
            each protocol's).
        seeds: explicit seeds.
        n_seeds: seeds 0..n-1 instead of the protocol's.
        store: the SQLite results store (created if missing; a foreign file is refused).
        work_dir: checkpoints go under WORK_DIR/checkpoints/<cell id>/.
        chunk_epochs: epochs per jitted call (checkpoints and progress between chunks).
        budget: fields of the protocol's budget to override (a run with any is then
            "<protocol>-custom-<hash>").
        backend: the physics backend of the Fetch tasks: mjx, or c (MuJoCo's C engine through
            mujoco.batch). Another backend than the protocol's gives other trials, in rows of
            their own.
        pool: where the cells run.
        host_devices: with local: CPU devices XLA splits a cell's seeds over (1: one device, as
            every committed result; more: the same trials with other float rounding, not the
            same bits; docs/performance.md measures what it gains).
    """
    from curious_bench import protocol as proto
    from curious_bench import runner, seed_sharding
    from curious_bench.store import Store

    check_at_least(1, host_devices=host_devices)
    pool.check()
    if host_devices != 1 and pool.executor != "local":
        raise CliError("--host-devices applies to the local executor")
    seed_sharding.request_host_devices(host_devices)
    cells = select_cells(protocol, task, agent, seeds, n_seeds, given(budget), backend)
    if chunk_epochs is None:
        chunk_epochs = proto.get_protocol(protocol).chunk_epochs
    runner.check_chunk_epochs(chunk_epochs)  # before the store is made
    executor = pool.build()
    _check_dir_writable(pathlib.Path(work_dir), "work directory")
    _check_dir_writable(pathlib.Path(store).parent, "the store's directory")
    enable_compile_cache()
    with Store(store) as db, contextlib.closing(executor):
        try:
            runner.run_cells(cells, db, work_dir, executor, chunk_epochs=chunk_epochs)
        except Interrupted as e:
            ids = [proto.trial_id(c, s) for c in cells for s in c.seeds]
            ended = len(db.ended(ids))
            e.detail = (f"{ended} of {len(ids)} trials ended in {store} and stay there; the "
                        f"other {len(ids) - ended} resume from their last checkpoint under "
                        f"{work_dir}/checkpoints when you rerun")
            raise
        print(f"{db.count('trials')} trials, {db.count('epochs')} epoch records in {store}")


def leaderboard(store: str = DEFAULT_STORE, out_dir: str = "results/leaderboard",
                protocol: Annotated[str | None, option("PROTOCOL", "all")] = None,
                baseline: str = "muvfa-random", figures: bool = True,
                seeds: Annotated[tuple[int, ...] | None, option("SEED [SEED ...]", "all")] = None
                ) -> None:
    """Write leaderboard.md/.csv/.html, records.csv and figures/ from the results store.

    Args:
        store: the SQLite results store written by `run`.
        out_dir: the output directory (created if missing).
        protocol: only this protocol's trials.
        baseline: the agent that significance marks compare against.
        figures: draw learning curves and per-module curves (embedded in the HTML).
        seeds: only these seeds' trials, e.g. to test a replication apart.
    """
    from curious_bench import leaderboard as lb

    if not pathlib.Path(store).is_file():
        raise CliError(f"no results store at {store} (run `curious-bench run` first)")
    paths = lb.write(store, out_dir, protocol, baseline, with_figures=figures, seeds=seeds)
    for path in paths.values():
        print(path)


def learnability(store: Annotated[tuple[str, ...], tyro.conf.arg(metavar="STORE [STORE ...]")],
                 out: Annotated[str | None, option("FILE", "print it only")] = None,
                 protocol_prefix: str = "",
                 at_epoch: Annotated[int | None, option("EPOCH", "the times table")] = None
                 ) -> None:
    """The learnability table, one module alone per learner: the sample-updates, env steps and
    wall time until eval success first reached 0.5 and 0.9, per group and seed, with the FLOPs
    of one sample-update; from any results stores (the learnability protocols', the legacy
    records' in leaderboard/legacy/learnability/records.sqlite).

    Args:
        store: the results stores to read.
        out: the Markdown file to write.
        protocol_prefix: only the protocols whose name starts with this.
        at_epoch: instead, each group's eval success per seed at this epoch (the fidelity
            ablation's table).
    """
    from curious_bench import learnability as view

    check_at_least(1, at_epoch=at_epoch)
    for path in store:
        if not pathlib.Path(path).is_file():
            raise CliError(f"no results store at {path}")
    groups = view.read([pathlib.Path(p) for p in store], protocol_prefix)
    if not groups:
        raise CliError(f"no finished trials in {', '.join(store)}"
                       + (f" of protocols {protocol_prefix}*" if protocol_prefix else ""))
    if at_epoch is not None:
        print(view.epoch_table(groups, at_epoch))
        return
    command = shlex.join(["curious-bench", "learnability", "--store", *store,
                          *(["--out", out] if out else []),
                          *(["--protocol-prefix", protocol_prefix] if protocol_prefix else [])])
    text = view.study_table(groups, command)
    if out is not None:
        _check_dir_writable(pathlib.Path(out).parent, "output directory")
        pathlib.Path(out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(out).write_text(text)
    print(text)


def scaling(study: str = "reduced",
            agent: Annotated[tuple[str, ...], tyro.conf.arg(metavar="AGENT [AGENT ...]")] = (),
            store: Annotated[str | None, option("FILE", "OUT/records.sqlite")] = None,
            out: Annotated[str | None, option("DIR", "leaderboard/scaling/<study>/")] = None,
            work_dir: str = DEFAULT_WORK_DIR,
            pool: Executor = ExecutorOptions()) -> None:
    """The scaling study: results and cost against the number of modules, in two series
    (Reach, or 4M's four modules for `full`, plus distractors; achievable modules from more
    cubes; `allocation` has the first only). Finished cells
    in the store are skipped; then the tables and figures are (re)written.

    Args:
        study: smoke (stand-in task, tests/CI only), reduced (a CPU's), allocation (time to
            0.9 against 1-16 modules at allocation's budget, 10 seeds) or full (paper budget);
            `curious-bench list` gives each one's budget (the scaling-* protocols).
        agent: more agents beside the study's curious and muvfa-random (a plug-in of yours,
            inverse-competence, ...): their cells run and their rows join the tables, marked
            against muvfa-random; the study's own trials and pre-registered test are unchanged.
        store: the SQLite results store.
        out: the output directory.
        work_dir: checkpoints go under WORK_DIR/checkpoints/<cell id>/ (on a cluster: a path
            every node can reach, so a retried cell resumes).
        pool: where the cells run.
    """
    from curious_bench import scaling as scaling_study

    spec = scaling_study.with_agents(scaling_study.get_study(study), agent)  # unknown: one line
    pool.check()
    out_dir = scaling_study.output_dir(spec, out)
    _check_dir_writable(out_dir, "output directory")
    _check_dir_writable(pathlib.Path(work_dir), "work directory")
    if store is not None:  # as `run --store`: its folder is made, or a one-line error
        _check_dir_writable(pathlib.Path(store).parent, "the store's directory")
    enable_compile_cache()
    command = shlex.join(["curious-bench", "scaling", "--study", study]
                         + (["--agent", *agent] if agent else []))
    paths = scaling_study.main(study, store, str(out_dir), work_dir, pool.build(),
                               command=command, agents=agent)
    for path in paths:
        print(path)


def compare(store_a: tyro.conf.Positional[str], store_b: tyro.conf.Positional[str],
            protocol: Annotated[str | None, option("PROTOCOL", "all")] = None,
            margin: float = 0.1, bitwise: bool = False,
            backends: Annotated[tuple[str, str] | None, option("A_BACKEND B_BACKEND",
                                                                "each store's own")] = None
            ) -> int:
    """Compare the trials two results stores share, cell by cell: bitwise, or else whether the
    two sets of seeds agree on final success and AUC (see docs, Reproducibility).

    Each cell is bitwise, consistent, different or undecided (too few seeds to tell); exits 1
    when a cell is different (with --bitwise: when a cell is not bitwise).

    Args:
        store_a: the first results store (e.g. the committed one).
        store_b: the second results store (e.g. your rerun).
        protocol: only this protocol's trials.
        margin: the equivalence band of the statistical check: the 90 % CI of the mean paired
            difference B - A of final success and of AUC must lie inside (-margin, +margin).
        bitwise: require every shared cell to be bitwise (the check for a refactor, on the
            same CPU kind and library versions).
        backends: two physics backends, e.g. mjx c: STORE_A's trials on the first against
            STORE_B's same experiments on the second (the two stores may be one).
    """
    from curious_bench import compare as cmp

    lines, status = cmp.report(store_a, store_b, protocol, margin, bitwise, backends)
    print("\n".join(lines))
    return status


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
              f"{b.n_eval} eval rollouts; "
              + _per_seed(p)
              + f"; physics {', '.join(p.backends)}"
              + (f"; learner preset {p.learner}" if p.learner != "original" else "")
              + ("; curious's LP window " + ", ".join(sorted({
                  str(p.window(t, "curious") or agents.get("curious").selector.window)
                  + (" (scaled to the budget)" if p.scale_window else "") for t in p.tasks}))
                 if "curious" in p.agents else "")
              + (f"; fault on {p.perturbation.module}'s sensor after "
                 f"{p.perturbation.after_epochs} epochs ({p.fault_env_steps:,} env steps), "
                 f"offset {p.perturbation.offset} m" if p.perturbation else "")
              + (f"; primary measure {p.primary.name}, {p.primary.agent} vs "
                 f"{p.primary.baseline}" if p.primary else ""))
    print("earlier protocol versions (their records are committed; `run` takes the current one):")
    for p in proto.retired_protocols():
        print(f"  {p.name} (v{p.version}): {p.description}; seeds {p.seeds[0]}-{p.seeds[-1]}; "
              f"physics {', '.join(p.backends)}")


def _per_seed(p) -> str:
    """'1.6 M env steps and 20.5 M sample-updates per seed' (`tier_summary`), from the budget:
    what a run costs, in the units that stay true on any machine."""
    from curious_bench import protocol as proto

    t = proto.tier_summary(p.train, 1)
    return (f"{t['env_steps'] / 1e6:.3g} M env steps and {t['sample_updates'] / 1e6:.3g} M "
            "sample-updates per seed")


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
    from curious_bench.tasks import render as video

    suffix = pathlib.Path(out).suffix.lower()
    if suffix not in (".gif", ".mp4"):  # checked before the checkpoint is restored and rolled out
        raise CliError(f"--out {out}: the video must be a .gif or an .mp4, got {suffix or 'none'}")
    if suffix == ".mp4" and not video.ffmpeg_available():
        raise CliError(f"--out: an .mp4 {video.FFMPEG_MISSING}")
    _check_dir_writable(pathlib.Path(out).resolve().parent, "output directory")
    episode = render_policy.render_trial(store, work_dir, trial_id, module, out, rollout_seed)
    print(f"{out} ({len(episode.qpos)} frames; the episode "
          f"{'succeeded' if episode.success[-1] > 0 else 'did not succeed'})")


COMMANDS = {"run": run, "leaderboard": leaderboard, "scaling": scaling,
            "learnability": learnability, "compare": compare, "list": list_, "render": render}


_ARG_LINE = re.compile(r"^(\s*)\S")


def unwrap_args(doc: str) -> str:
    """`doc` with each Google-style `Args:` entry on one line. tyro keeps a docstring's line
    break wherever the next line starts with a non-letter ("(", a digit, a quote), so a
    hard-wrapped entry would show its line breaks mid-sentence in --help; one line per entry
    lets the help formatter wrap whole sentences to the terminal."""
    out, in_args, entry_indent = [], False, None
    for line in doc.splitlines():
        indent = len(_ARG_LINE.match(line).group(1)) if line.strip() else None
        if line.strip() == "Args:":
            in_args, entry_indent = True, None
        elif in_args and indent is not None:
            if entry_indent is None:
                entry_indent = indent
            if indent > entry_indent:  # a continuation: join it to its entry
                out[-1] = f"{out[-1]} {line.strip()}"
                continue
            if indent < entry_indent:
                in_args = False
        out.append(line)
    return "\n".join(out)


def _commands() -> dict:
    from curious_bench import protocol as proto

    names = ", ".join(proto.list_protocols())
    for fn in COMMANDS.values():
        fn.__doc__ = unwrap_args(fn.__doc__ or "").replace("PROTOCOLS", names)
    return COMMANDS


def main(argv: list[str] | None = None) -> int:
    try:
        with interrupts.raising():
            status = tyro.extras.subcommand_cli_from_dict(
                _commands(), prog="curious-bench", args=argv,
                description="curious_bench: every agent on every task under one protocol. "
                "`curious-bench run` alone runs the default benchmark, the allocation "
                "protocol, into results/results.sqlite; `curious-bench list` names every "
                "task, agent and protocol.")
    except UserError as e:  # bad input only: a bug (any other exception) shows its traceback
        reason = (str(e).splitlines() or [type(e).__name__])[0]
        print(f"curious-bench: error: {reason}", file=sys.stderr)
        return 2
    except Interrupted as e:
        name = signal.Signals(e.signum).name
        args = sys.argv[1:] if argv is None else argv
        print(f"curious-bench: interrupted by {name}" + (f": {e.detail}" if e.detail else "")
              + f"; rerun: curious-bench {shlex.join(args)}", file=sys.stderr)
        return 128 + e.signum
    return status if isinstance(status, int) else 0  # a command may return its exit status


def script_main(args_type: type, run: Callable, argv: list[str] | None = None, *,
                prog: str, description: str = "") -> int:
    """A benchmark script's command line, built as the subcommands are: `args_type` (a
    dataclass whose fields document themselves) parsed by tyro, its `check()` run where it has
    one (tyro would box an error raised while building it), then `run(args)`. Bad input is one
    line and exit status 2, SIGINT / SIGTERM one line and 130 / 143, as for `curious-bench`."""
    try:
        with interrupts.raising():
            args = tyro.cli(args_type, args=argv, prog=prog,
                            description=description.split("\n\n")[0])
            getattr(args, "check", lambda: None)()
            run(args)
    except UserError as e:
        print(f"{prog}: error: {(str(e).splitlines() or [type(e).__name__])[0]}",
              file=sys.stderr)
        return 2
    except Interrupted as e:
        print(f"{prog}: interrupted by {signal.Signals(e.signum).name}", file=sys.stderr)
        return 128 + e.signum
    return 0


def entry() -> None:
    code = main()
    if code in {128 + s for s in interrupts.SIGNALS}:
        interrupts.exit_now(code)  # an interrupted chunk's native threads may still run
    sys.exit(code)


if __name__ == "__main__":
    entry()
