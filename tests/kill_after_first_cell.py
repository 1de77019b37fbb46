"""Crash injection for test_cli's kill-and-rerun test, loaded into a child `curious-bench run`
through the agent plug-in hook ($CURIOUS_BENCH_AGENT_MODULES): the child SIGKILLs itself right
after the store commits its first finished cell, so the kill point is exact, not a race."""

import os
import signal

from curious_bench.store import Store

_write_results = Store.write_results


def _write_then_die(self, *args, **kwargs):
    kept = _write_results(self, *args, **kwargs)
    os.kill(os.getpid(), signal.SIGKILL)
    return kept


Store.write_results = _write_then_die
