"""tools/develop_readout.py on a store the test writes: per trial, Reach's mastery, the epoch its
LP reaches 0, and quarter means of selection, LP and the Push modules' success, as the develop
pilot's note shows them."""

import numpy as np
from synthetic import cell_result, write

from curious_bench import protocol as proto
from curious_bench.store import Store


def _store(tmp_path, p_push: np.ndarray):
    """One `curious` trial of the smoke protocol, 8 epochs, stand-in modules reach, push0,
    distract0: Reach mastered at epoch 2, its LP 0 from epoch 4, Push at 0.5 from epoch 7;
    selection probabilities `0.9 - p_push`, `p_push`, 0.1."""
    cell, = proto.get_protocol("smoke").cells(agents=("curious",), seeds=(0,))
    epochs = len(p_push)
    reach = np.array([0.2, 0.95, 1, 1, 1, 1, 1, 1])
    push = np.array([0.0, 0.0, 0.1, 0.1, 0.3, 0.3, 0.5, 0.7])
    modules = np.stack([reach, push, np.full(epochs, np.nan)], -1)[None]
    result = cell_result(cell, np.nanmean(modules, -1), modules=modules)
    lp_reach = np.array([0.5, 0.4, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    result.records["lp"] = np.stack([lp_reach, push / 2, np.zeros(epochs)], -1)[None]
    result.records["selector_probs"] = np.stack(
        [0.9 - p_push, p_push, np.full(epochs, 0.1)], -1)[None]
    result.records["competence"] = np.zeros((1, epochs, 3))
    with Store(tmp_path / "r.sqlite") as store:
        write(store, result)
    return cell, str(tmp_path / "r.sqlite")


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip("|").split("|")]


def test_quarters_of_selection_lp_and_push_success(benchmark_script, tmp_path):
    tool = benchmark_script("develop_readout", "tools")
    cell, path = _store(tmp_path, np.full(8, 0.3))
    header, rule, row = tool.readout(path, "smoke")
    cells = _cells(row)
    steps = cell.train.n_envs * cell.train.cycles_per_epoch * 10  # the stand-in's T = 10
    assert cells[:4] == ["curious 0", "8", f"{2 * steps // 1000}k", "4"]
    assert cells[4:6] == ["0.60, 0.60, 0.60, 0.60", "0.30, 0.30, 0.30, 0.30"]
    assert cells[6] == "0.450, 0.100, 0.000, 0.000"
    assert cells[7:] == ["0.00, 0.10, 0.30, 0.60", "0.70"]
    assert len(_cells(header)) == len(_cells(rule)) == len(cells)
    assert tool.readout(path, "quick")[2:] == []  # another protocol


def test_practice_until_the_push_modules_are_learned(benchmark_script, tmp_path):
    tool = benchmark_script("develop_readout", "tools")
    # epoch 8 is after Push's 0.5: it does not count
    _, path = _store(tmp_path, np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5, 0.5, 0.9]))
    header, rule, row = tool.until_push(path, "smoke")
    assert _cells(row) == ["curious 0", "7", "4", f"{2.3 / 7:.2f}", "0.10", "0.50"]
    assert len(_cells(header)) == len(_cells(rule)) == 6
