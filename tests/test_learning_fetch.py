"""The shared learner on the real MJX task: Reach-only (ModularFetch-1A-v2) is learned within a
few CPU minutes (the session's `reach_run`: 12 000 env steps and 2 400 updates per seed, three
vmapped seeds, through the runner)."""

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # minutes of compile and training: `-m "not slow"` skips it

def test_reach_is_learned_on_the_mjx_task(reach_run):
    _, _, result = reach_run
    success = result.records["eval_success_mean"]  # (seeds, epochs), 20 episodes each
    assert np.all(success[:, 0] <= 0.2), success  # it starts unable to reach
    # Measured at commit time: last-3-epoch means 0.98, 1.00, 0.98 (60 episodes per seed).
    assert success[:, -3:].mean() >= 0.9, success
    assert np.all(success[:, -3:].mean(1) >= 0.8), success
