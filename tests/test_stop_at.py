"""A budget's `stop_at`: each seed's trial ends once its mean eval success has held the level
for two epochs in a row, independently of the seeds it was vmapped with."""

import dataclasses

import numpy as np
import pytest
import synthetic

from curious_bench import protocol as proto
from curious_bench import runner
from curious_bench.baselines.train import TrainConfig
from curious_bench.core.errors import UserError

SMOKE = proto.get_protocol("smoke")
SUCCESS = np.array([[0.2, 0.95, 0.96, 0.97, 0.99],   # held from epoch 2: ends at epoch 3
                    [0.95, 0.5, 0.92, 0.93, 0.2],    # a single epoch does not count: epoch 4
                    [0.1, 0.9, 0.1, 0.9, 0.1]])      # never two in a row


def _result(stop_at):
    cell = proto.CellSpec(proto.STANDIN_TASK, "muvfa-random", tuple(range(len(SUCCESS))),
                          dataclasses.replace(SMOKE.train, n_epochs=SUCCESS.shape[1],
                                              stop_at=stop_at),
                          SMOKE.name, SMOKE.version)
    return synthetic.cell_result(cell, SUCCESS, env_steps_per_epoch=100)


def test_a_seed_stops_where_it_has_held_the_level_two_epochs():
    assert _result(0.9).stopped_epoch == (3, 4, None)
    assert _result(None).stopped_epoch == (None, None, None)
    assert not runner._all_ended(_result(0.9).records, 0.9)  # seed 2 still trains
    assert runner._all_ended(_result(0.05).records, 0.05)


def test_each_trial_is_stored_up_to_its_own_stop():
    trials, epochs = runner.result_rows(_result(0.9))
    counts = [sum(e["trial_id"] == t["trial_id"] for e in epochs) for t in trials]
    assert counts == [3, 4, 5]
    assert [t["env_steps"] for t in trials] == [300, 400, 500]
    assert all(t.get("status", "finished") == "finished" for t in trials)


def test_stop_at_is_in_a_trial_id_only_when_set():
    cell = SMOKE.cells()[0]
    assert "stop_at" not in proto.resolved_config(cell)["train"]
    stopped = dataclasses.replace(cell, train=dataclasses.replace(cell.train, stop_at=0.9))
    assert proto.resolved_config(stopped)["train"]["stop_at"] == 0.9
    assert proto.trial_id(stopped, 0) != proto.trial_id(cell, 0)


@pytest.mark.parametrize("bad", [0.0, 1.5, -0.1])
def test_a_stop_level_outside_the_unit_interval_is_refused(bad):
    with pytest.raises(UserError, match="stop_at must be in"):
        TrainConfig(stop_at=bad)
