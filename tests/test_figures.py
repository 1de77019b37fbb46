"""Figure helpers that decide what is drawn (no pixels compared)."""

import numpy as np

from curious_bench import figures


def test_many_distractors_are_drawn_as_one_mean_line():
    names = ["reach"] + [f"distract{d}" for d in range(15)]
    achievable = np.array([True] + [False] * 15)
    lp = np.zeros((3, 16))
    lp[:, 0] = [0.0, 0.5, 0.2]
    lp[:, 1] = [0.0, 0.3, 0.0]  # one distractor's LP moved: its mean line shows it, 0.3 / 15
    lines = dict(figures._module_lines(lp, names, achievable))
    assert list(lines) == ["reach", "15 distractors (mean)"]
    np.testing.assert_allclose(lines["15 distractors (mean)"], [0.0, 0.02, 0.0])
    # Few distractors keep their own lines; never-recorded (all-NaN) modules are left out.
    few = np.array([[0.1, 0.2, np.nan]])
    assert [k for k, _ in figures._module_lines(few, ["reach", "distract0", "distract1"],
                                               np.array([True, False, False]))] == [
        "reach", "distract0"]
