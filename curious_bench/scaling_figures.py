"""Figures of the scaling study (matplotlib, Agg): rows from `curious_bench.scaling`.

- `results_figure`: per series, the study's module's median env steps to 0.9 (solid) and 0.5
  (dashed) against the number of modules on log-log axes, one line per agent, bars from the
  first to the third quartile over seeds (a censored seed counting at its budget) and hollow
  markers where the median is censored; the ratio of each agent's median time to the
  baseline's; final achievable success and AUC (95 % CI bars). ▲ / ▼ mark a one-tailed
  Mann-Whitney difference from the baseline agent (alpha 0.01 each way).
- `cost_figure`: each cell's wall time, training env steps/s and peak memory against the number
  of modules.
"""

from __future__ import annotations

import pathlib
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator, NullLocator  # noqa: E402

from curious_bench.figures import save_figure  # noqa: E402

SUCCESS = (("final", "final success (achievable)"), ("auc", "AUC success (achievable)"))
COSTS = (("wall_s", "cell wall time (s)"), ("env_steps_per_s", "training env steps / s"),
         ("peak_memory_mib", "peak memory (MiB)"))


def _series(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["series"] for r in rows))


def _line(rows: list[dict], key: str, **match) -> tuple[np.ndarray, list[dict]]:
    picked = sorted((r for r in rows if all(r[k] == v for k, v in match.items())),
                    key=lambda r: r["n_modules"])
    return np.asarray([r["n_modules"] for r in picked]), picked


def _times(ax, study, rows: list[dict], series: str) -> None:
    """Median time to 0.9 (solid) and 0.5 (dashed) against N on log-log axes, bars from the
    first to the third quartile over seeds; hollow markers where the median is censored."""
    module = study.competence_module
    for agent in study.agents:
        x, picked = _line(rows, "t90", series=series, agent=agent)
        picked = [r for r in picked if np.isfinite(r["t90"])]
        if not picked:
            continue
        x = np.asarray([r["n_modules"] for r in picked])
        color = None
        for t, style in (("t90", "-"), ("t50", "--")):
            y = np.asarray([r[t] for r in picked])
            span = np.asarray([[r[t] - r[f"{t}_q25"], r[f"{t}_q75"] - r[t]] for r in picked]).T
            bars = ax.errorbar(x, y, yerr=np.clip(span, 0, None), marker="o", ms=4, capsize=3,
                               ls=style, color=color, label=f"{agent}, to 0.{t[1]}")
            color = bars[0].get_color()
            censored = np.asarray([r[f"{t}_censored"] for r in picked], bool)
            ax.plot(x[censored], y[censored], "o", ms=9, mfc="none", color=color)
            for xi, yi, r in zip(x, y, picked):
                if r[f"{t}_mark"] in ("▲", "▼"):
                    ax.annotate(r[f"{t}_mark"], (xi, yi), textcoords="offset points",
                                xytext=(0, 6), ha="center", color=color)
    ax.set(xscale="log", yscale="log", xlabel="number of modules N",
           title=f"{series} series", ylabel=f"{module}: env steps to 0.9 (solid), 0.5 (dashed)")
    _n_ticks(ax, rows, series)


def _ratio(ax, study, rows: list[dict], series: str) -> None:
    """Each agent's median time to 0.9 over the baseline's, per N (a censored median makes
    the ratio a bound: hollow)."""
    _, base = _line(rows, "t90", series=series, agent=study.baseline)
    base = {r["n_modules"]: r for r in base}
    for agent in study.agents:
        if agent == study.baseline:
            continue
        x, picked = _line(rows, "t90", series=series, agent=agent)
        pairs = [(r, base[r["n_modules"]]) for r in picked if r["n_modules"] in base]
        if not pairs:
            continue
        x = np.asarray([r["n_modules"] for r, _ in pairs])
        y = np.asarray([r["t90"] / b["t90"] for r, b in pairs])
        bound = np.asarray([r["t90_censored"] or b["t90_censored"] for r, b in pairs], bool)
        line, = ax.plot(x, y, marker="o", ms=4, label=f"{agent} / {study.baseline}")
        ax.plot(x[bound], y[bound], "o", ms=9, mfc="none", color=line.get_color())
    ax.axhline(1.0, color="gray", lw=0.8)
    ax.set(xscale="log", xlabel="number of modules N", ylabel="ratio of median times to 0.9",
           title=f"{series} series")
    _n_ticks(ax, rows, series)


def _n_ticks(ax, rows: list[dict], series: str) -> None:
    """The series' module counts as the ticks of a log x axis."""
    ns = sorted({r["n_modules"] for r in rows if r["series"] == series})
    if ns:
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.xaxis.set_minor_locator(NullLocator())


def results_figure(study, rows: list[dict], path: pathlib.Path) -> pathlib.Path:
    """Per series (a column): time to competence against N (log-log), the ratio of the
    agents' median times, final success and AUC (mean ± 95 % CI)."""
    series = _series(rows) or ["(no results)"]
    panels = 2 + len(SUCCESS)
    fig, axes = plt.subplots(panels, len(series), squeeze=False,
                             figsize=(4.8 * len(series), 3.4 * panels))
    for col, name in enumerate(series):
        _times(axes[0, col], study, rows, name)
        _ratio(axes[1, col], study, rows, name)
        for row, (key, label) in enumerate(SUCCESS, start=2):
            ax = axes[row, col]
            for agent in study.agents:
                x, picked = _line(rows, key, series=name, agent=agent)
                if not picked:
                    continue
                y = np.asarray([r[key] for r in picked])
                bars = ax.errorbar(x, y, yerr=[r[f"{key}_ci"] for r in picked], marker="o",
                                   ms=4, capsize=3, label=agent)
                for xi, yi, r in zip(x, y, picked):
                    if r[f"{key}_mark"] in ("▲", "▼"):
                        ax.annotate(r[f"{key}_mark"], (xi, yi), textcoords="offset points",
                                    xytext=(0, 6), ha="center", color=bars[0].get_color())
            ax.set(xlabel="number of modules N", ylabel=label, title=f"{name} series",
                   ylim=(-0.05, 1.05))
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        for ax in axes[:, col]:
            ax.grid(alpha=0.3, which="both")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
    # Wrapped to the figure's width: a one-series figure is too narrow for one long line.
    title = (f"scaling study {study.study}: medians, quartile bars over seeds, hollow: "
             f"censored (a bound); ▲/▼ vs {study.baseline} (one-tailed Mann-Whitney, "
             "α = 0.01 each way)")
    fig.suptitle(textwrap.fill(title, width=55 * len(series)), fontsize=10, y=0.998)
    return save_figure(fig, path)


def cost_figure(rows: list[dict], path: pathlib.Path) -> pathlib.Path:
    fig, axes = plt.subplots(1, len(COSTS), figsize=(4.6 * len(COSTS), 3.4))
    agents = list(dict.fromkeys(r["agent"] for r in rows))
    for ax, (key, label) in zip(axes, COSTS):
        for name in _series(rows):
            for agent in agents:
                x, picked = _line(rows, key, series=name, agent=agent)
                if picked:
                    ax.plot(x, [r[key] for r in picked], marker="o", ms=4,
                            label=f"{name}: {agent}")
        ax.set(xlabel="number of modules", ylabel=label)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("scaling study: cost per cell (all seeds in one program)", fontsize=9)
    return save_figure(fig, path)

