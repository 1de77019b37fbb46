"""Per trial of a develop-style store (Reach, Push modules, distractors): where practice went and
whether the Push modules moved, in quarters of the run. The develop pilot's tables
(notes/2026-12-22-develop-pilot.md) are its output (`--protocol`: develop-pilot unless told).

    python tools/develop_readout.py leaderboard/develop/pilot/results.sqlite

One markdown row per finished trial: Reach's first epoch at eval success 0.9 (env steps), the
first epoch after it at which Reach's LP is 0, and per quarter of the run the means over its epochs
of Reach's selection probability, the Push modules' summed selection probability, Reach's LP
and the Push modules' mean eval success; then that mean's maximum over the run. A custom budget
of the protocol (`<protocol>-custom-<hash>`) counts as the protocol.

`--until-push`: instead, per trial, where practice went until the Push modules were learned:
the first epoch at which their mean eval success reaches 0.5, and their summed selection
probability averaged over the epochs up to it, over those before Reach's LP is 0, and over
those from then up to it.
"""

from __future__ import annotations

import argparse

import numpy as np

from curious_bench.store import Store


def _quarters(x: np.ndarray, digits: int = 2) -> str:
    return ", ".join(f"{q.mean():.{digits}f}" for q in np.array_split(x, 4))


def _trials(path: str, protocol: str) -> list:
    with Store(path, create=False) as store:
        return [t for t in store.trials() if t.meta["protocol"] == protocol
                or t.meta["protocol"].startswith(f"{protocol}-custom-")]


def _reach_and_push(trial) -> tuple[np.ndarray, int | None, int | None]:
    """Push modules' columns, Reach's first 0.9 and the first epoch after it with Reach's LP 0
    (0-based epoch indices; None where never)."""
    names, e = trial.module_names, trial.epochs
    reach = names.index("reach")
    push = np.array([i for i, n in enumerate(names) if n.startswith("push")])
    mastered = np.flatnonzero(e["eval_success"][:, reach] >= 0.9)
    first = int(mastered[0]) if mastered.size else None
    after = np.arange(len(e["env_steps"])) > (first if first is not None else len(e["env_steps"]))
    zero = np.flatnonzero((e["lp"][:, reach] == 0) & after)
    return push, first, int(zero[0]) if zero.size else None


def _table(path: str, protocol: str, header: tuple[str, ...], row) -> list[str]:
    """A markdown table: `header`, then `row(trial)`'s cells for each finished trial."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for trial in _trials(path, protocol):
        cells = [f"{trial.meta['agent']} {trial.meta['seed']}", *row(trial)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _quarters_row(trial) -> list[str]:
    e = trial.epochs
    steps, success, lp, probs = e["env_steps"], e["eval_success"], e["lp"], e["selector_probs"]
    reach = trial.module_names.index("reach")
    push, first, zero = _reach_and_push(trial)
    push_success = success[:, push].mean(1)
    return [str(len(steps)), f"{int(steps[first]) // 1000}k" if first is not None else "never",
            str(zero + 1) if zero is not None else "never", _quarters(probs[:, reach]),
            _quarters(probs[:, push].sum(1)), _quarters(lp[:, reach], 3),
            _quarters(push_success), f"{push_success.max():.2f}"]


def readout(path: str, protocol: str) -> list[str]:
    """The table's lines for the finished trials of `protocol` in store `path`."""
    return _table(path, protocol, (
        "agent, seed", "epochs", "Reach t90", "Reach's LP 0 from epoch", "Reach's p",
        "Push modules' p (summed)", "Reach's LP", "Push modules' mean eval success", "max"),
        _quarters_row)


def _mean(x: np.ndarray) -> str:
    return f"{x.mean():.2f}" if x.size else "-"


def _until_push_row(trial) -> list[str]:
    e = trial.epochs
    push, _, zero = _reach_and_push(trial)
    learned = np.flatnonzero(e["eval_success"][:, push].mean(1) >= 0.5)
    end = int(learned[0]) + 1 if learned.size else len(e["env_steps"])
    p = e["selector_probs"][:end, push].sum(1)
    split = min(zero, end) if zero is not None else end
    return [str(end) if learned.size else "never", str(zero + 1) if zero is not None else "never",
            _mean(p), _mean(p[:split]), _mean(p[split:])]


def until_push(path: str, protocol: str) -> list[str]:
    """The `--until-push` table's lines for the finished trials of `protocol` in store `path`."""
    return _table(path, protocol, (
        "agent, seed", "Push modules' 0.5 at epoch", "Reach's LP 0 from epoch",
        "Push modules' p (summed) up to their 0.5", "before Reach's LP 0", "from it to 0.5"),
        _until_push_row)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store")
    parser.add_argument("--protocol", default="develop-pilot")
    parser.add_argument("--until-push", action="store_true",
                        help="where practice went until the Push modules reached 0.5")
    args = parser.parse_args(argv)
    table = until_push if args.until_push else readout
    print("\n".join(table(args.store, args.protocol)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
