"""Stop a running cell with a signal at spread moments, as a user would, and record each stop.

    python tools/signal_check.py --out leaderboard/benchmarks/signal_check.json

Each try starts `curious-bench run` (by default `allocation`'s first seed group of `curious`
on the C backend, into a scratch store and work dir that the tries share, so later tries resume
from earlier checkpoints and land in other phases: start-up, compile, a chunk in flight, a
checkpoint being written), sends it the signal after its delay, and records the exit status, the
one-line stop and anything that looks like a crash (a traceback, a native error). A try passes
with exit 128 + the signal, exactly one `curious-bench: interrupted by` line and no crash text.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import tyro

CRASH = ("Traceback", "Segmentation fault", "BLAS", "ERROR:absl", "core dumped")


@dataclasses.dataclass
class Args:
    out: pathlib.Path = pathlib.Path("leaderboard/benchmarks/signal_check.json")
    delays: tuple[float, ...] = (4.0, 9.0, 15.0, 22.0, 30.0, 38.0, 47.0, 57.0, 68.0, 80.0)
    signal: str = "TERM"
    run: tuple[str, ...] = ("--protocol", "allocation", "--backend", "c", "--agent", "curious",
                            "--seeds", "0", "1", "2", "3", "4")


def one_try(argv: list[str], delay: float, signum: int, log: pathlib.Path) -> dict:
    with open(log, "wb") as err:
        child = subprocess.Popen([sys.executable, "-m", "curious_bench.cli", *argv],
                                 stdout=subprocess.DEVNULL, stderr=err)
        time.sleep(delay)
        ended_before = child.poll() is not None
        child.send_signal(signum)
        code = child.wait(timeout=600)
    text = log.read_text(errors="replace")
    lines = [ln for ln in text.splitlines() if ln.startswith("curious-bench: interrupted by")]
    crashes = [c for c in CRASH if c in text]
    return {"delay_s": delay, "exit": code, "ended_before_signal": ended_before,
            "stop_lines": lines, "crash_text": crashes,
            "passed": code == 128 + signum and len(lines) == 1 and not crashes}


def main(args: Args) -> dict:
    signum = signal.Signals["SIG" + args.signal]
    with tempfile.TemporaryDirectory() as scratch:
        root = pathlib.Path(scratch)
        argv = ["run", *args.run, "--store", str(root / "r.sqlite"), "--work-dir",
                str(root / "work")]
        tries = []
        for i, delay in enumerate(args.delays):
            tries.append(one_try(argv, delay, signum, root / f"try{i}.log"))
            print(json.dumps(tries[-1]), flush=True)
    record = {"command": f"python tools/signal_check.py --out {args.out}",
              "date": datetime.date.today().isoformat(), "run": list(args.run),
              "signal": args.signal, "tries": tries,
              "passed": sum(t["passed"] for t in tries)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"{record['passed']} of {len(tries)} tries passed")
    return record


if __name__ == "__main__":
    main(tyro.cli(Args))
