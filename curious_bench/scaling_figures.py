"""Figures of the scaling study (matplotlib, Agg): rows from `curious_bench.scaling`.

- `results_figure`: final achievable success, AUC and the study's module's median env steps to
  0.5 (dashed) and 0.9 (solid) success against the number of modules, one panel per series and
  metric, one line per agent (95 % CI error bars on success; on times, bars from the fastest to
  the slowest seed, a censored seed counting at its budget, and hollow markers where the median
  is censored); ▲ / ▼ mark a one-tailed Mann-Whitney difference from the baseline agent
  (alpha 0.01).
- `cost_figure`: training env steps/s, compile time and peak memory against the number of modules.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from curious_bench.figures import save_figure  # noqa: E402

METRICS = (("final", "final success (achievable)"), ("auc", "AUC success (achievable)"),
           ("t90", "env steps to 0.5 / 0.9 success"))
COSTS = (("env_steps_per_s", "training env steps / s"), ("compile_s", "compile time (s)"),
         ("peak_memory_mib", "peak memory (MiB)"))


def _series(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["series"] for r in rows))


def _line(rows: list[dict], key: str, **match) -> tuple[np.ndarray, list[dict]]:
    picked = sorted((r for r in rows if all(r[k] == v for k, v in match.items())),
                    key=lambda r: r["n_modules"])
    return np.asarray([r["n_modules"] for r in picked]), picked


def results_figure(study, rows: list[dict], path: pathlib.Path) -> pathlib.Path:
    series = _series(rows) or ["(no results)"]
    fig, axes = plt.subplots(len(METRICS), len(series), squeeze=False,
                             figsize=(4.8 * len(series), 3.4 * len(METRICS)))
    for col, name in enumerate(series):
        for row, (key, label) in enumerate(METRICS):
            ax = axes[row, col]
            for agent in study.agents:
                x, picked = _line(rows, key, series=name, agent=agent)
                if not picked:
                    continue
                y = np.asarray([r[key] for r in picked])
                if key == "t90":  # median times to 0.5 and 0.9, seed ranges, censoring
                    bars = None
                    for t, style in (("t50", "--"), ("t90", "-")):
                        ty = np.asarray([r[t] for r in picked])
                        span = np.asarray([[r[t] - r[f"{t}_lo"], r[f"{t}_hi"] - r[t]]
                                           for r in picked]).T
                        color = None if bars is None else bars[0].get_color()
                        line = ax.errorbar(x, ty, yerr=span, marker="o", ms=4, capsize=3,
                                           ls=style, color=color,
                                           label=f"{agent}, to 0.{t[1]}")
                        bars = bars or line
                        censored = np.asarray([r[f"{t}_censored"] for r in picked], bool)
                        ax.plot(x[censored], ty[censored], "o", ms=8, mfc="none",
                                color=bars[0].get_color())
                else:
                    err = np.asarray([r[f"{key}_ci"] for r in picked])
                    bars = ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, label=agent)
                for xi, yi, r in zip(x, y, picked):
                    if r[f"{key}_mark"]:
                        ax.annotate(r[f"{key}_mark"], (xi, yi), textcoords="offset points",
                                    xytext=(0, 6), ha="center", color=bars[0].get_color())
            ax.set(xlabel="number of modules", ylabel=label, title=f"{name} series")
            if key == "t90":
                ax.set_ylabel(f"{study.competence_module}: {label}\n(median, seed range; "
                              "hollow: censored)")
                ax.set_ylim(bottom=0)
            else:
                ax.set_ylim(-0.05, 1.05)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(f"scaling study {study.study}: mean ± 95 % CI over seeds; "
                 f"▲/▼ vs {study.baseline} (Mann-Whitney, α = 0.01)", fontsize=9)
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

