"""Figures (matplotlib, Agg backend: no display needed).

- `learning_curves`: achievable-mean success per agent over env steps, with a 95 % CI band
  (Student-t over seeds; with one seed, the Bernoulli CI of its n_eval rollouts).
- `module_curves`: one run's per-module evaluation success, competence, LP and selection
  probability over epochs, in the style of the appendix's Fig. 2.
- `developmental`: the same over seeds (their mean), one column per agent, against env steps.
- `around_fault`: one module's eval success, LP and selection probability around a sensory
  fault, one column per agent, each seed faint and their mean bold.
"""

from __future__ import annotations

import json
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from curious_bench import stats  # noqa: E402
from curious_bench.store import Trial  # noqa: E402


def _n_eval(trial: Trial) -> int:
    return int(json.loads(trial.meta["config_json"])["train"]["n_eval"])


def curve_band(trials: list[Trial]):
    """(env steps, mean success, CI half-width) of a group of seeds of one (task, agent)."""
    lengths = {t.epochs["eval_success_mean"].shape[0] for t in trials}
    if len(lengths) > 1:  # never truncate silently: these are not runs of one budget
        raise ValueError(f"{trials[0].meta['task']} {trials[0].meta['agent']}: seeds have "
                         f"different numbers of epochs {sorted(lengths)}")
    curves = np.stack([t.epochs["eval_success_mean"] for t in trials])
    steps = trials[0].epochs["env_steps"]
    if len(trials) > 1:
        mean, half = stats.seed_ci(curves)
    else:
        mean, half = curves[0], stats.bernoulli_ci(np.clip(curves[0], 0, 1), _n_eval(trials[0]))
    return steps, mean, half


def learning_curves(groups: dict[str, list[Trial]], title: str, path: pathlib.Path):
    """One line per agent (`groups`: agent -> its seeds' trials) with its CI band."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for agent, trials in groups.items():
        steps, mean, half = curve_band(trials)
        line, = ax.plot(steps, mean, marker="o", ms=3, label=f"{agent} (n={len(trials)})")
        ax.fill_between(steps, np.clip(mean - half, 0, 1), np.clip(mean + half, 0, 1),
                        color=line.get_color(), alpha=0.2)
    ax.set(xlabel="training env steps", ylabel="success (achievable modules)", ylim=(-0.02, 1.02),
           title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


PANELS = (("eval_success", "eval success"), ("competence", "competence"),
          ("lp", "learning progress"), ("selector_probs", "selection probability"))


def module_curves(trial: Trial, title: str, path: pathlib.Path):
    """Per-module curves of one run against env steps (the learning curves' axis), two panels
    a row so that they stay legible at a page's width; panels with no records say so instead
    of plotting zeros."""
    fig, axes = plt.subplots(2, len(PANELS) // 2, figsize=(9.0, 6.4), sharex=True)
    steps, names = trial.epochs["env_steps"], trial.module_names
    for i, (ax, (key, label)) in enumerate(zip(axes.flat, PANELS)):
        ax.set(title=label, xlabel="training env steps" if i >= len(PANELS) // 2 else None)
        ax.grid(alpha=0.3)
        values = trial.epochs.get(key)
        if values is None or not np.isfinite(values).any():
            ax.text(0.5, 0.5, "not recorded by this agent", ha="center", va="center",
                    transform=ax.transAxes, fontsize=10, color="gray")
            continue
        for label_m, curve in _module_lines(values, names, trial.achievable):
            ax.plot(steps, curve, label=label_m)
        ax.legend(fontsize=9)
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, path)


DEVELOPMENT_PANELS = (("eval_success", "eval success"), ("lp", "learning progress"),
                      ("selector_probs", "selection probability"))


def developmental(groups: dict[str, list[Trial]], title: str, path: pathlib.Path):
    """The appendix's Fig. 2 over seeds: per module, the mean over each agent's seeds of eval
    success, LP and selection probability against env steps; one column per agent."""
    rows = len(DEVELOPMENT_PANELS)
    fig, axes = plt.subplots(rows, len(groups), squeeze=False, sharex=True, sharey="row",
                             figsize=(4.2 * len(groups), 2.6 * rows))
    for column, (agent, trials) in enumerate(groups.items()):
        steps = trials[0].epochs["env_steps"]
        for row, (key, label) in enumerate(DEVELOPMENT_PANELS):
            ax = axes[row, column]
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{agent} (mean of {len(trials)} seeds)", fontsize=9)
            if column == 0:
                ax.set_ylabel(label)
            if row == len(DEVELOPMENT_PANELS) - 1:
                ax.set_xlabel("training env steps")
            runs = [t.epochs.get(key) for t in trials]
            if any(r is None for r in runs) or not np.isfinite(np.stack(runs)).any():
                ax.text(0.5, 0.5, "not recorded by this agent", ha="center", va="center",
                        transform=ax.transAxes, fontsize=9, color="gray")
                continue
            runs = np.stack(runs)  # (seeds, epochs, modules); NaN where not evaluated
            seen = np.isfinite(runs).sum(axis=0)
            mean = np.where(seen > 0, np.nansum(runs, axis=0) / np.maximum(seen, 1), np.nan)
            for name, curve in _module_lines(mean, trials[0].module_names, trials[0].achievable):
                ax.plot(steps, curve, label=name)
            ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def around_fault(groups: dict[str, list[Trial]], module: str, fault_steps: float, title: str,
                 path: pathlib.Path):
    """`module`'s eval success, LP and selection probability against env steps, one column per
    agent (`groups`: agent -> its seeds' trials): each seed faint, their mean bold, the fault
    a dashed line."""
    rows = len(DEVELOPMENT_PANELS)
    fig, axes = plt.subplots(rows, len(groups), squeeze=False, sharex=True, sharey="row",
                             figsize=(4.6 * len(groups), 2.5 * rows))
    for column, (agent, trials) in enumerate(groups.items()):
        color = f"C{column}"
        for row, (key, label) in enumerate(DEVELOPMENT_PANELS):
            ax = axes[row, column]
            ax.grid(alpha=0.3)
            ax.axvline(fault_steps, color="k", ls="--", lw=1)
            if row == 0:
                ax.set_title(f"{agent} ({len(trials)} seeds)", fontsize=10)
            if column == 0:
                ax.set_ylabel(f"{module}: {label}")
            if row == rows - 1:
                ax.set_xlabel("training env steps (dashed: the fault)")
            runs = [t.epochs.get(key) for t in trials]
            if any(r is None for r in runs):
                ax.text(0.5, 0.5, "not recorded by this agent", ha="center", va="center",
                        transform=ax.transAxes, fontsize=9, color="gray")
                continue
            m = trials[0].module_names.index(module)
            steps = trials[0].epochs["env_steps"]
            curves = np.stack([r[:, m] for r in runs])
            for curve in curves:
                ax.plot(steps, curve, color=color, alpha=0.2, lw=0.8)
            ax.plot(steps, curves.mean(0), color=color, lw=2, label="mean of seeds")
            if key != "lp":  # a probability: on one scale for every agent
                ax.set_ylim(-0.02, 1.02)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


MAX_DISTRACTOR_LINES = 2  # more distractor modules than this are drawn as one mean line


def _module_lines(values: np.ndarray, names: list[str], achievable: np.ndarray):
    """(label, curve) per module to draw; many distractors become one line, their mean (they
    are interchangeable, and 15 overlapping lines would hide the achievable modules)."""
    n = values.shape[1]
    achievable = achievable if achievable.size == n else np.ones(n, bool)
    distractors = np.flatnonzero(~achievable)
    grouped = distractors.size > MAX_DISTRACTOR_LINES
    for m in range(n):
        if (grouped and not achievable[m]) or not np.isfinite(values[:, m]).any():
            continue
        yield (names[m] if m < len(names) else f"m{m}"), values[:, m]
    if grouped and np.isfinite(values[:, distractors]).any():
        yield f"{distractors.size} distractors (mean)", np.nanmean(values[:, distractors], axis=1)


def save_figure(fig, path: pathlib.Path) -> pathlib.Path:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
