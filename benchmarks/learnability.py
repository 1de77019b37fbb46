"""Learnability of one module alone: the learner-efficiency and fidelity-ablation tables, read
from results stores.

The runs are protocols like any other, run by the runner into a store (one seed derivation,
one record format, resumable from checkpoints):

    curious-bench run --protocol learnability-small --store leaderboard/learnability/results.sqlite
    curious-bench run --protocol learnability --store leaderboard/learnability/results.sqlite

(`learnability-small`: Push(cube 0) alone with the `small` learner preset, 3 seeds;
`learnability`: Push(cube 0) and Pick&Place(cube 0) with half of its goals on the table, the
original learner at batch 4 864, 2 seeds; both end a seed at 0.9 held two epochs, the budget's
`stop_at`). The records of the old training driver are in
`leaderboard/legacy/learnability/records.sqlite` (`tools/import_legacy_records.py`).

    python benchmarks/learnability.py study --out leaderboard/learnability/README.md \
        leaderboard/legacy/learnability/records.sqlite [STORE ...]

writes the study's table: per (protocol, task, agent) group and seed, the sample-updates, env
steps and wall time until the eval success first reaches 0.5 and 0.9 (`>N`: not within the N of
the run), with the FLOPs of one sample-update and the machine's fp32 matmul rate to read the
wall times by.

    python benchmarks/learnability.py table --epoch 6 --protocol-prefix legacy-learnability_push0 \
        leaderboard/legacy/learnability/records.sqlite

prints each group's success at one epoch (the fidelity ablation's fixed budget) as a markdown
table, with the lift probe's success on goals in the air where the record has one.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
from typing import Annotated, Union

import numpy as np
import tyro

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from learner_peak import update_cost  # noqa: E402  (XLA's FLOP count of one update)

from curious_bench import cli, leaderboard, stats, tasks  # noqa: E402
from curious_bench.baselines import agents  # noqa: E402
from curious_bench.core.errors import UserError  # noqa: E402
from curious_bench.store import Store, Trial  # noqa: E402

THRESHOLDS = stats.COMPETENCE_THRESHOLDS  # the study table's success levels
PEAK_RECORD = (pathlib.Path(__file__).resolve().parents[1] / "leaderboard" / "benchmarks"
               / "learner_peak.json")


def read(paths: list[pathlib.Path], prefix: str = "") -> dict[leaderboard.Key, list[Trial]]:
    """The finished trials of the stores at `paths` (of protocols starting with `prefix`),
    grouped as the leaderboard groups them."""
    trials = []
    for path in paths:
        with Store(path, create=False) as store:
            trials += [t for t in store.trials() if t.meta["protocol"].startswith(prefix)]
    return leaderboard.group(trials)


def config(t: Trial) -> dict:
    return json.loads(t.meta["config_json"])


def sample_updates(t: Trial) -> np.ndarray:
    """Per epoch, the sample-updates (updates x batch) per seed so far, from the budget."""
    train = config(t)["train"]
    per_epoch = train["cycles_per_epoch"] * train["n_updates"] * train["batch_size"]
    return t.epochs["epoch"] * per_epoch


def wall(t: Trial) -> np.ndarray:
    """Per epoch, seconds of training so far, compile excluded: a legacy record's own clock; a
    runner trial's clock (since its cell began) less the cell's compile time."""
    if "legacy" in config(t):
        return t.epochs["wall_time"]
    return t.epochs["wall_time"] - (t.meta["compile_time"] or 0.0)


def label(t: Trial) -> str:
    """'3 x 128, batch 256, 12.8 su/step': the learner and its sample-updates per env step."""
    c = config(t)
    hidden = c["agent"].get("hidden") or c["agent"]["ddpg"]["hidden"]
    train = c["train"]
    ratio = train["n_updates"] * train["batch_size"] / (train["n_envs"] * 50)
    return (f"{len(hidden)} x {'/'.join(map(str, sorted(set(hidden))))}, "
            f"batch {train['batch_size']}, {ratio:g} su/step")


def flops(t: Trial) -> float:
    """FLOPs per sample-update: the legacy record's where it has one, else XLA's count for one
    compiled update of the trial's learner (its widths, the SPEC's otherwise) at its batch on
    its task (one compile; an ablation variant counts on its base task, same shapes)."""
    c = config(t)
    if c.get("legacy", {}).get("flops_per_sample_update") is not None:
        return c["legacy"]["flops_per_sample_update"]
    hidden = c["agent"].get("hidden") or c["agent"]["ddpg"]["hidden"]
    hp = dataclasses.replace(agents.DDPGConfig(), hidden=tuple(hidden))
    env = tasks.make(t.meta["task"].split("+")[0])
    return update_cost(env, hp, c["train"]["batch_size"])


def _when(curve, x, threshold: float, fmt) -> str:
    """x at the first epoch where `curve` reaches `threshold`, '>x[-1]' if never
    (`stats.time_to_competence`, the leaderboard's rule, on any x axis)."""
    time = stats.time_to_competence(np.asarray(curve)[:, None], x, threshold)
    return (">" if time.censored[0] else "") + fmt(float(time.steps[0]))


def _matmul_rate(path: pathlib.Path = PEAK_RECORD) -> str:
    """The fp32 matmul rate `learner_peak.py` measured, to read wall times against (2-core
    machines here differ by about 2x)."""
    if not path.exists():
        return "No matmul-rate record (`benchmarks/learner_peak.py`) to read the wall times by."
    r = json.loads(path.read_text())
    return (f"fp32 matmul at the 3 x 256 learner's shapes, batch {r['args']['batch']}: "
            f"{r['matmul']['flops_per_s'] / 1e9:.0f} GFLOP/s on {r['device']} "
            f"({r['date'][:10]}, `{r['command']}`).")


def _mean_curve(trials: list[Trial]) -> np.ndarray | None:
    """The seeds' mean success per epoch, where their epochs match (None where they do not:
    seeds stopped at different epochs)."""
    if len({len(t.epochs["epoch"]) for t in trials}) != 1:
        return None
    return np.mean([t.epochs["eval_success_mean"] for t in trials], axis=0)


_SCI = lambda v: f"{v:.3g}"  # noqa: E731
_KILO = lambda v: f"{v / 1000:.0f}k"  # noqa: E731
_SECS = lambda v: f"{v:.0f}"  # noqa: E731


def _times(curve, t: Trial, threshold: float) -> str:
    """'sample-updates / env steps / wall s' until `curve` first reached `threshold`."""
    xs = (sample_updates(t), t.epochs["env_steps"], wall(t))
    return " / ".join(_when(curve, x, threshold, f) for x, f in zip(xs, (_SCI, _KILO, _SECS)))


def _run(curve, t: Trial) -> str:
    return (f"{_SCI(sample_updates(t)[-1])} / {_KILO(t.epochs['env_steps'][-1])} / "
            f"{_SECS(wall(t)[-1])}, {curve[-1]:.2f}")


def study_table(groups: dict[leaderboard.Key, list[Trial]], command: str = "") -> str:
    """Markdown: one summary row per group (its seeds' mean curve), then per group and seed the
    sample-updates, env steps and wall time until eval success first reached each of
    THRESHOLDS, censored at the run's end; with FLOPs per sample-update and the devices."""
    times = [f"to {h}: sample-updates / env steps / wall s" for h in THRESHOLDS]
    summary = ["| protocol, task | learner | MFLOP / sample-update | seeds | "
               + " | ".join(f"mean to {h}: sample-updates / env steps / s" for h in THRESHOLDS)
               + " | mean at the end |",
               "|---|---|---|---|" + "---|" * len(THRESHOLDS) + "---|"]
    details, devices = [], set()
    for key, trials in sorted(groups.items()):
        first = trials[0]
        devices.update(t.meta["device"] for t in trials)
        mean, cost = _mean_curve(trials), flops(first)
        summary.append(
            f"| {key.protocol}<br>{key.task} | {label(first)} | {cost / 1e6:.2f} | "
            f"{len(trials)} | " + " | ".join(
                "" if mean is None else _times(mean, first, h) for h in THRESHOLDS)
            + f" | {'' if mean is None else _run(mean, first)} |")
        details += [f"### {key.protocol}", "",
                    f"{key.task}, {label(first)}, {cost / 1e6:.2f} MFLOP per sample-update.", "",
                    "| seed | " + " | ".join(times)
                    + " | run: sample-updates / env steps / wall s, final success |",
                    "|---|" + "---|" * len(THRESHOLDS) + "---|"]
        for t in trials:
            curve = t.epochs["eval_success_mean"]
            details.append(f"| {t.meta['seed']} | "
                           + " | ".join(_times(curve, t, h) for h in THRESHOLDS)
                           + f" | {_run(curve, t)} |")
        details.append("")
    head = ["# Learnability: one module alone, per learner", "",
            f"Generated by `{command}`." if command else "", "",
            "Eval success against the sample-updates (updates x batch), env steps and wall "
            "time (compile excluded; the seeds of a cell vmapped in one program) of each run: "
            "the first time it reached 0.5 and 0.9, `>N` where it never did within the run's "
            "N. The summary reads the seeds' mean curve (blank where the seeds ran different "
            "numbers of epochs); the sections below give each seed. su/step: sample-updates per "
            "env step. Protocols `legacy-*` are the records of the old learnability driver (its "
            "seeds are `jax.random.split(key(0), n)`, not the runner's), re-derived by "
            "`tools/import_legacy_records.py`.", "",
            "Devices: " + "; ".join(sorted(devices)) + ". " + _matmul_rate(), "",
            "## Summary", ""]
    return "\n".join(head + summary + ["", "## Per seed", ""] + details)


def epoch_table(groups: dict[leaderboard.Key, list[Trial]], epoch: int) -> str:
    """Markdown: one row per group, its eval success at `epoch` per seed and mean, and the lift
    probe's success on goals in the air where there is one; a group short of `epoch` says how
    far it got."""
    rows = ["| protocol | task | seeds | env steps/seed | success per seed | mean | "
            "lifted-goal success per seed |", "|---|---|---|---|---|---|---|"]
    for key, trials in sorted(groups.items()):
        head = f"| {key.protocol} | {key.task} | {len(trials)} |"
        done = min(len(t.epochs["epoch"]) for t in trials)
        if done < epoch:
            rows.append(f"{head} {int(trials[0].epochs['env_steps'][done - 1])} (epoch {done} "
                        f"of {epoch} so far) | | | |")
            continue
        success = [float(t.epochs["eval_success_mean"][epoch - 1]) for t in trials]
        lifted = [t.epochs.get("lift_probe_success", np.full(epoch, np.nan))[epoch - 1]
                  for t in trials]
        lifted_text = (" / ".join(f"{x:.2f}" for x in lifted) if np.isfinite(lifted).all()
                       else "-")
        rows.append(f"{head} {int(trials[0].epochs['env_steps'][epoch - 1])} | "
                    f"{' / '.join(f'{x:.2f}' for x in success)} | {np.mean(success):.2f} | "
                    f"{lifted_text} |")
    return "\n".join(rows)


@dataclasses.dataclass(frozen=True)
class Study:
    """The learnability table: per group a summary row, then each seed's times."""

    stores: tyro.conf.Positional[tuple[pathlib.Path, ...]]
    """results stores to read"""
    out: pathlib.Path | None = None
    """the markdown file to write"""
    protocol_prefix: str = ""
    """only protocols whose name starts with this"""


@dataclasses.dataclass(frozen=True)
class Table:
    """Each group's success at one epoch (the fidelity ablation's table)."""

    stores: tyro.conf.Positional[tuple[pathlib.Path, ...]]
    """results stores to read"""
    epoch: int
    """the epoch to read"""
    protocol_prefix: str = ""
    """only protocols whose name starts with this"""

    def check(self) -> None:
        cli.check_at_least(1, epoch=self.epoch)


Command = Union[Annotated[Study, tyro.conf.subcommand("study")],
                Annotated[Table, tyro.conf.subcommand("table")]]


def run(args: Study | Table, command: str = "") -> None:
    groups = read(list(args.stores), args.protocol_prefix)
    if not groups:
        raise UserError(f"no finished trials in {', '.join(map(str, args.stores))}"
                        + (f" of protocols {args.protocol_prefix}*" if args.protocol_prefix
                           else ""))
    if isinstance(args, Table):
        print(epoch_table(groups, args.epoch))
        return
    text = study_table(groups, command=command)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    print(text)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = "python benchmarks/learnability.py " + " ".join(argv)
    return cli.script_main(Command, lambda args: run(args, command), argv,
                           prog="benchmarks/learnability.py", description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
