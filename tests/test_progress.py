"""Progress that answers "how long": a cell's time left, and the run's."""

import dataclasses
import io
from types import SimpleNamespace

from rich.console import Console
from rich.progress import Progress

from curious_bench import protocol as proto
from curious_bench import runner


def test_a_cells_estimate_comes_once_its_first_epoch_is_done():
    assert runner.pace_remaining(30.0, 0, 10) is None
    assert runner.pace_remaining(120.0, 3, 10) == 280.0  # 40 s per epoch, 7 left
    assert runner.pace_remaining(50.0, 10, 10) == 0.0


def test_the_terminal_bar_shows_an_estimate_after_one_slow_epoch():
    # rich's own column averages the last 30 s: one update minutes apart gives it nothing.
    column = runner._PaceRemaining()
    with Progress(console=Console(file=io.StringIO())) as bar:
        task = bar.add_task("cell", total=10, completed=2, first_epoch=2)
        bar.update(task, completed=3)
        t = bar.tasks[0]
        t.start_time -= 90.0  # 90 s for the one epoch run here
        assert column.render(t).plain == runner._clock(90.0 * 7)


def test_the_run_estimates_what_its_other_cells_have_left():
    cells = proto.get_protocol("smoke").cells()
    longer = dataclasses.replace(cells[1], train=dataclasses.replace(cells[1].train, n_epochs=4))
    todo = [cells[0], longer, cells[2]]
    done = [SimpleNamespace(cell=cells[0], cell_id=proto.cell_id(cells[0]), wall_time=20.0)]
    # 10 s per epoch (2 epochs in 20 s); 4 + 2 epochs left
    assert runner.run_progress(done, todo) == ("cells 1 of 3 done, about 0:01:00 left at the "
                                               "pace so far")
