"""The learnability view of a store: one module alone, per learner.

Training runs are protocols (`learnability`, `learnability-small`, or any run of a
single-module task); this reads their stores and writes the table `curious-bench learnability`
prints: per (protocol, task, agent) group as the leaderboard groups trials, a summary row from
the seeds' mean curve, then each seed's sample-updates, env steps and wall time until its eval
success first reached 0.5 and 0.9 (`>N`: not within the run's N), with XLA's FLOP count of one
sample-update; or, at one epoch, each group's success per seed (the fidelity ablation's table).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib

import numpy as np

from curious_bench import results, stats, tasks
from curious_bench.baselines import agents, ddpg
from curious_bench.store import Store, Trial

THRESHOLDS = stats.COMPETENCE_THRESHOLDS  # the study table's success levels
# The fp32 matmul rate `benchmarks/learner_peak.py` measured, beside the wall times.
PEAK_RECORD = pathlib.Path("leaderboard") / "benchmarks" / "learner_peak.json"


def read(paths: list[pathlib.Path], prefix: str = "") -> dict[results.Key, list[Trial]]:
    """The finished trials of the stores at `paths` (of protocols starting with `prefix`),
    grouped as the leaderboard groups them."""
    trials = []
    for path in paths:
        with Store(path, create=False) as store:
            trials += [t for t in store.trials() if t.meta["protocol"].startswith(prefix)]
    return results.group(trials)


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


def _hidden(c: dict) -> list[int]:
    """A stored config's hidden widths: a legacy record's own key, else the agent's DDPG."""
    return c["agent"].get("hidden") or c["agent"]["ddpg"]["hidden"]


def label(t: Trial) -> str:
    """'3 x 128, batch 256, 12.8 su/step': the learner and its sample-updates per env step."""
    c = config(t)
    hidden, train = _hidden(c), c["train"]
    ratio = sample_updates(t)[-1] / t.epochs["env_steps"][-1]  # whatever the episode length
    return (f"{len(hidden)} x {'/'.join(map(str, sorted(set(hidden))))}, "
            f"batch {train['batch_size']}, {ratio:g} su/step")


def flops(t: Trial) -> float:
    """FLOPs per sample-update: the legacy record's where it has one, else XLA's count for one
    compiled update of the trial's learner (its widths, the SPEC's otherwise) at its batch on
    its task (one compile; an ablation variant counts on its base task, same shapes)."""
    c = config(t)
    if c.get("legacy", {}).get("flops_per_sample_update") is not None:
        return c["legacy"]["flops_per_sample_update"]
    hp = dataclasses.replace(agents.ActorCriticConfig(), hidden=tuple(_hidden(c)))
    env = tasks.make(t.meta["task"].split("+")[0])
    return ddpg.flops_per_sample_update(env, hp, c["train"]["batch_size"])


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


def _stopped(t: Trial) -> bool:
    """The trial ended at its budget's `stop_at`: the level was first held at its last epoch."""
    curve = t.epochs["eval_success_mean"]
    return stats.first_held(curve, config(t)["train"].get("stop_at")) == len(curve) - 1


def _mean_curve(trials: list[Trial]) -> tuple[np.ndarray, Trial] | tuple[None, None]:
    """The seeds' mean success per epoch, and the trial whose epochs it runs over. Where seeds
    ended at different epochs because each stopped at its budget's `stop_at` (it held the level
    for two epochs), a stopped seed's last success is carried on to the longest seed's end;
    (None, None) where the epochs differ for any other reason."""
    longest = max(trials, key=lambda t: len(t.epochs["epoch"]))
    n = len(longest.epochs["epoch"])
    if any(len(t.epochs["epoch"]) != n and not _stopped(t) for t in trials):
        return None, None
    curves = [np.pad(c, (0, n - len(c)), mode="edge")
              for c in (t.epochs["eval_success_mean"] for t in trials)]
    return np.mean(curves, axis=0), longest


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


def study_table(groups: dict[results.Key, list[Trial]], command: str = "") -> str:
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
        (mean, axis), cost = _mean_curve(trials), flops(first)
        summary.append(
            f"| {key.protocol}<br>{key.task}<br>physics {key.backend} | {label(first)} | "
            f"{cost / 1e6:.2f} | "
            f"{len(trials)} | " + " | ".join(
                "" if mean is None else _times(mean, axis, h) for h in THRESHOLDS)
            + f" | {'' if mean is None else _run(mean, axis)} |")
        details += [f"### {key.protocol}, physics {key.backend}", "",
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
            "N. The summary reads the seeds' mean curve; where a budget's stop level ended "
            "seeds at different epochs (each after holding the level for two epochs), a "
            "stopped seed's last success is carried on to the last seed's end, and the cell's "
            "clock is the last seed's (blank where seeds ran different numbers of epochs for "
            "any other reason); the sections below give each seed. su/step: sample-updates per "
            "env step. Protocols `legacy-*` are the records of the old learnability driver (its "
            "seeds are `jax.random.split(key(0), n)`, not the runner's), re-derived by "
            "`tools/import_legacy_records.py`.", "",
            "Devices: " + "; ".join(sorted(devices)) + ". " + _matmul_rate(), "",
            "## Summary", ""]
    return "\n".join(head + summary + ["", "## Per seed", ""] + details)


def epoch_table(groups: dict[results.Key, list[Trial]], epoch: int) -> str:
    """Markdown: one row per group, its eval success at `epoch` per seed and mean, and the lift
    probe's success on goals in the air where there is one; a group short of `epoch` says how
    far it got."""
    rows = ["| protocol | task | seeds | env steps/seed | success per seed | mean | "
            "lifted-goal success per seed |", "|---|---|---|---|---|---|---|"]
    for key, trials in sorted(groups.items()):
        head = f"| {key.protocol} | {key.task}, physics {key.backend} | {len(trials)} |"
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
