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
import json
import sqlite3

import numpy as np


def _quarters(x: np.ndarray, digits: int = 2) -> str:
    return ", ".join(f"{q.mean():.{digits}f}" for q in np.array_split(x, 4))


def readout(store: str, protocol: str) -> list[str]:
    """The table's lines for the finished trials of `protocol` in `store`, by agent and seed."""
    con = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    trials = con.execute(
        "SELECT trial_id, agent, seed, module_names_json FROM trials WHERE status = 'finished' "
        "AND (protocol = ? OR protocol LIKE ?) ORDER BY protocol, agent, seed",
        (protocol, f"{protocol}-custom-%")).fetchall()
    lines = ["| agent, seed | epochs | Reach t90 | Reach's LP 0 from epoch | Reach's p | "
             "Push modules' p (summed) | Reach's LP | Push modules' mean eval success | max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for trial_id, agent, seed, names in trials:
        names = json.loads(names)
        rows = con.execute("SELECT env_steps, eval_success_json, lp_json, selector_probs_json "
                           "FROM epochs WHERE trial_id = ? ORDER BY epoch", (trial_id,)).fetchall()
        steps = np.array([r[0] for r in rows])
        success = np.array([[np.nan if v is None else v for v in json.loads(r[1])] for r in rows])
        lp = np.array([json.loads(r[2]) for r in rows])
        probs = np.array([json.loads(r[3]) for r in rows])
        reach = names.index("reach")
        push = [i for i, n in enumerate(names) if n.startswith("push")]
        mastered = np.flatnonzero(success[:, reach] >= 0.9)
        t90 = f"{steps[mastered[0]] // 1000}k" if mastered.size else "never"
        zero = np.flatnonzero((lp[:, reach] == 0) & (np.arange(len(rows)) > (
            mastered[0] if mastered.size else len(rows))))
        lp_zero = str(zero[0] + 1) if zero.size else "never"
        push_success = success[:, push].mean(1)
        lines.append(f"| {agent} {seed} | {len(rows)} | {t90} | {lp_zero} | "
                     f"{_quarters(probs[:, reach])} | {_quarters(probs[:, push].sum(1))} | "
                     f"{_quarters(lp[:, reach], 3)} | {_quarters(push_success)} | "
                     f"{push_success.max():.2f} |")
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
