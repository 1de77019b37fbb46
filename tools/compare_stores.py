"""Compare the per-epoch records of the trials two results stores share, bitwise.

    python tools/compare_stores.py A.sqlite B.sqlite [--protocol quick]

A trial's id hashes its whole config, so a trial id in both stores is the same experiment; its
epochs must then agree in every recorded number (wall times aside) if the program computing
them did not change. Used to check that a refactor left DDPG's results as they were. Exit 1 on
any difference, 2 when the stores share no trial.
"""

from __future__ import annotations

import argparse
import sqlite3
import sys

FIELDS = ("env_steps", "eval_success_mean", "eval_success_json", "competence_json", "lp_json",
          "selector_probs_json", "metrics_json")
OLD_COLUMNS = {"eval_success_mean": "success_mean", "eval_success_json": "success_json",
               "selector_probs_json": "probs_json"}  # schemas 1-2's names (store.OLD_COLUMNS)


def epochs(path: str, protocol: str | None) -> dict[tuple[str, int], tuple]:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    old = con.execute("PRAGMA user_version").fetchone()[0] < 3
    columns = [OLD_COLUMNS.get(f, f) if old else f for f in FIELDS]
    query = (f"SELECT e.trial_id, e.epoch, {', '.join('e.' + c for c in columns)} FROM epochs e "
             "JOIN trials t USING (trial_id) WHERE t.status = 'finished'")
    rows = con.execute(query + (" AND t.protocol = ?" if protocol else ""),
                       [protocol] if protocol else []).fetchall()
    con.close()
    return {(r[0], r[1]): r[2:] for r in rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--protocol")
    args = parser.parse_args()
    a, b = epochs(args.a, args.protocol), epochs(args.b, args.protocol)
    shared = sorted(a.keys() & b.keys())
    if not shared:
        print("the stores share no finished trial", file=sys.stderr)
        return 2
    differ = [k for k in shared if a[k] != b[k]]
    trials = sorted({k[0] for k in shared})
    print(f"{len(trials)} shared trials, {len(shared)} epochs: "
          + ("identical" if not differ else f"{len(differ)} epochs differ, first {differ[0]}"))
    for key in differ[:3]:
        for field, x, y in zip(FIELDS, a[key], b[key]):
            if x != y:
                print(f"  {key} {field}: {str(x)[:80]} != {str(y)[:80]}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
