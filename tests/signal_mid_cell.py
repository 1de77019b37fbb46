"""Signal injection inside a running cell, for tests/test_signals.py, loaded into a child
`curious-bench run` through the agent plug-in hook ($CURIOUS_BENCH_AGENT_MODULES): the child
sends itself SIG$CURIOUS_BENCH_TEST_SIGNAL (INT or TERM) at the moment
$CURIOUS_BENCH_TEST_SIGNAL_AT names, so each stop point is exact, not a race:

  chunk       as the runner starts waiting for its first jitted chunk (computation in flight)
  callback    from inside the C backend's third physics call (an XLA thread, mid-chunk)
  checkpoint  as the first checkpoint starts being written
"""

import os
import signal

from curious_bench import interrupts
from curious_bench.baselines import checkpoint
from curious_bench.tasks import physics

SIGNAL_ENV, AT_ENV = "CURIOUS_BENCH_TEST_SIGNAL", "CURIOUS_BENCH_TEST_SIGNAL_AT"
_calls = []


def _send():
    os.kill(os.getpid(), signal.Signals["SIG" + os.environ[SIGNAL_ENV]])


def _once(real, at_call: int = 1):
    def wrapped(*args, **kwargs):
        _calls.append(1)
        if len(_calls) == at_call:
            _send()
        return real(*args, **kwargs)

    return wrapped


_AT = os.environ.get(AT_ENV)
if _AT == "chunk":
    interrupts.wait = _once(interrupts.wait)
elif _AT == "callback":
    physics.CPhysics._step_host = _once(physics.CPhysics._step_host, at_call=3)
elif _AT == "checkpoint":
    checkpoint.save = _once(checkpoint.save)
