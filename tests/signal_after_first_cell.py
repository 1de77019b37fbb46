"""Signal injection for test_cli's stop-and-rerun tests, loaded into a child `curious-bench run`
through the agent plug-in hook ($CURIOUS_BENCH_AGENT_MODULES): the child sends itself the
signal named by $CURIOUS_BENCH_TEST_SIGNAL (KILL, INT or TERM; default KILL) right after the
store commits its first finished cell, so the stop point is exact, not a race."""

import os
import signal

from curious_bench.store import Store

SIGNAL_ENV = "CURIOUS_BENCH_TEST_SIGNAL"
_write_results = Store.write_results


def _write_then_signal(self, *args, **kwargs):
    kept = _write_results(self, *args, **kwargs)
    os.kill(os.getpid(), signal.Signals["SIG" + os.environ.get(SIGNAL_ENV, "KILL")])
    return kept


Store.write_results = _write_then_signal
