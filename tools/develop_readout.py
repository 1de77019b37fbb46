"""Per trial of a develop-style store (Reach, Push modules, distractors): where practice went and
whether the Push modules moved, in quarters of the run. The develop pilot's tables
(notes/2026-12-22-develop-pilot.md) are its output (`--protocol`: develop-pilot unless told).

    python tools/develop_readout.py leaderboard/develop/pilot/results.sqlite

One markdown row per finished trial: Reach's first epoch at eval success 0.9 (env steps), the
first epoch after it at which Reach's LP is 0, and per quarter of the run the means over its epochs
of Reach's selection probability, the Push modules' summed selection probability, Reach's LP
and the Push modules' mean eval success; then that mean's maximum over the run. A custom budget
of the protocol (`<protocol>-custom-<hash>`) counts as the protocol.
"""

from __future__ import annotations

import argparse

import numpy as np

from curious_bench.store import Store


def _quarters(x: np.ndarray, digits: int = 2) -> str:
    return ", ".join(f"{q.mean():.{digits}f}" for q in np.array_split(x, 4))


def readout(path: str, protocol: str) -> list[str]:
    """The table's lines for the finished trials of `protocol` in store `path`."""
    with Store(path, create=False) as store:
        trials = [t for t in store.trials() if t.meta["protocol"] == protocol
                  or t.meta["protocol"].startswith(f"{protocol}-custom-")]
    lines = ["| agent, seed | epochs | Reach t90 | Reach's LP 0 from epoch | Reach's p | "
             "Push modules' p (summed) | Reach's LP | Push modules' mean eval success | max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for trial in trials:
        names, e = trial.module_names, trial.epochs
        steps, success, lp, probs = (e["env_steps"], e["eval_success"], e["lp"],
                                     e["selector_probs"])
        reach = names.index("reach")
        push = [i for i, n in enumerate(names) if n.startswith("push")]
        mastered = np.flatnonzero(success[:, reach] >= 0.9)
        t90 = f"{int(steps[mastered[0]]) // 1000}k" if mastered.size else "never"
        after = np.arange(len(steps)) > (mastered[0] if mastered.size else len(steps))
        zero = np.flatnonzero((lp[:, reach] == 0) & after)
        lp_zero = str(zero[0] + 1) if zero.size else "never"
        push_success = success[:, push].mean(1)
        lines.append(f"| {trial.meta['agent']} {trial.meta['seed']} | {len(steps)} | {t90} | "
                     f"{lp_zero} | {_quarters(probs[:, reach])} | "
                     f"{_quarters(probs[:, push].sum(1))} | {_quarters(lp[:, reach], 3)} | "
                     f"{_quarters(push_success)} | {push_success.max():.2f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store")
    parser.add_argument("--protocol", default="develop-pilot")
    args = parser.parse_args(argv)
    print("\n".join(readout(args.store, args.protocol)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
