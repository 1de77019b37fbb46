"""`curious-bench compare`: bitwise where the bits agree; otherwise an equivalence test per cell
on final success and AUC that passes a small difference and fails a large one. On stores the
tests write (`synthetic`, no training), and on the committed quick store for the old schema."""

import pathlib
import shutil

import numpy as np
import pytest
import synthetic

from curious_bench import cli
from curious_bench import compare as cmp
from curious_bench import protocol as proto
from curious_bench.store import Store

QUICK = pathlib.Path(__file__).parents[1] / "leaderboard" / "quick" / "results.sqlite"
ALLOCATION = proto.get_protocol("allocation")
EPOCHS = 10
CELL = ("allocation", ALLOCATION.version, ALLOCATION.tasks[0], "curious")  # its first 5 seeds


def _curves(seeds, agent: str) -> np.ndarray:
    """Rising success curves, one per seed, different per agent and seed."""
    rng = np.random.default_rng([len(agent), *seeds])
    rise = np.linspace(0.05, 0.8, EPOCHS)
    return np.clip(rise + rng.uniform(-0.05, 0.05, (len(seeds), EPOCHS)), 0.0, 1.0)


def _store(tmp_path, shift=lambda i: 0.0, epochs=slice(None), groups=1) -> str:
    """A store of allocation's first `groups` cells of curious and its first of muvfa-random,
    CELL's i-th seed's mean eval success shifted by `shift(i)` in the epochs `epochs` selects
    (0-based); the same curves in every store this writes, the shift aside."""
    path = tmp_path / f"store{len(list(tmp_path.iterdir()))}.sqlite"
    cells = (ALLOCATION.cells(agents=("curious",))[:groups]
             + ALLOCATION.cells(agents=("muvfa-random",))[:1])
    with Store(path) as store:
        for cell in cells:
            success = _curves(cell.seeds, cell.agent_name)
            if cell == cells[0]:
                success[:, epochs] += np.array([shift(i) for i in range(len(cell.seeds))])[:, None]
            synthetic.write(store, synthetic.cell_result(cell, success))
    return str(path)


def _cell(cells):
    (cell,) = [c for c in cells if (c.protocol, c.version, c.task, c.agent) == CELL]
    return cell


def test_a_store_against_itself_is_bitwise_everywhere(tmp_path, capsys):
    # two stores written alike, and a committed store of the first schema against itself
    for a, b in ((_store(tmp_path), _store(tmp_path)), (QUICK, QUICK)):
        assert cli.main(["compare", str(a), str(b), "--bitwise"]) == 0
        out = capsys.readouterr().out.splitlines()
        assert out[-1].endswith("0 consistent within +-0.1, 0 different, 0 undecided")
        assert len(out) > 2 and all(line.endswith(": bitwise") for line in out[:-1])


def test_a_small_difference_is_consistent_and_a_large_one_is_not(tmp_path, capsys):
    # Seeds differing by a few hundredths either way, in one epoch: not bitwise, consistent.
    base = _store(tmp_path)
    small = _store(tmp_path, lambda s: (-1) ** s * 0.02 * (s + 1), slice(4, 5))
    cell = _cell(cmp.compare(base, small, "allocation"))
    assert not cell.bitwise and cell.differing_epochs == 5
    assert cell.largest[0] == pytest.approx(0.10)
    assert cell.consistent(0.1)
    assert cli.main(["compare", base, small]) == 0
    assert cli.main(["compare", base, small, "--bitwise"]) == 1
    capsys.readouterr()
    # Every seed 0.3 better in every epoch: final and AUC both shifted, far outside the band.
    large = _store(tmp_path, lambda s: 0.3 + 0.01 * s)
    cell = _cell(cmp.compare(base, large, "allocation"))
    final, auc = cell.measures
    assert final.low > 0.25 and auc.low > 0.25 and not cell.consistent(0.1)
    assert cli.main(["compare", base, large]) == 1
    line = [ln for ln in capsys.readouterr().out.splitlines() if "1A15D-v2 curious:" in ln][0]
    assert "50 epochs differ" in line and line.endswith("different: outside +-0.1")
    assert cell.verdict(0.1) == cmp.DIFFERENT
    # A wide margin the user chose is taken as given.
    assert cell.consistent(0.5)


def test_too_few_seeds_is_undecided_with_the_seeds_that_would_decide(tmp_path, capsys):
    # Seeds spread +-0.1 about no difference: the CIs cross the band's edge; exit 0.
    base = _store(tmp_path)
    spread = _store(tmp_path, lambda s: (-1) ** s * 0.12)
    cell = _cell(cmp.compare(base, spread, "allocation"))
    assert cell.verdict(0.1) == cmp.UNDECIDED
    final = cell.measures[0]
    need = final.seeds_for(0.1)
    assert need is not None and need > cell.seeds
    def half(n):
        return cmp.sps.t.ppf(0.95, n - 1) * final.sd / n ** 0.5

    assert abs(final.mean) + half(need) < 0.1 <= abs(final.mean) + half(need - 1)  # the fewest
    assert cli.main(["compare", base, spread]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "1A15D-v2 curious:" in ln][0]
    assert "undecided at +-0.1" in line and f"about {need} seeds" in line
    # a mean difference at least the margin: no number of seeds would show it
    assert cmp.Measure("x", 0.15, 0.0, 0.3, 0.1, 5).seeds_for(0.1) is None


def test_bad_inputs_are_one_line(tmp_path, capsys):
    base = _store(tmp_path)
    assert cli.main(["compare", base, str(tmp_path / "none.sqlite")]) == 2
    assert f"no results store at {tmp_path / 'none.sqlite'}" in capsys.readouterr().err
    # '?', '#' and '%' in a name are part of the path, not the URI's query (which would open,
    # or create, "a" read-write and lose mode=ro)
    odd = tmp_path / "a?b#c%d.sqlite"
    shutil.copy(base, odd)
    assert cli.main(["compare", base, str(odd), "--bitwise"]) == 0
    assert not (tmp_path / "a").exists()
    capsys.readouterr()
    assert cli.main(["compare", base, base, "--margin", "0"]) == 2
    assert "--margin must be in (0, 1)" in capsys.readouterr().err
    assert cli.main(["compare", base, base, "--protocol", "nope"]) == 2
    assert "share no finished trial of protocol 'nope'" in capsys.readouterr().err


def test_a_protocols_seed_groups_are_compared_as_one_set_of_seeds(tmp_path):
    """allocation's 10 seeds per agent run as two 5-seed cells: one comparison of 10 seeds."""
    store = _store(tmp_path, groups=2)
    cells = {c.agent: c for c in cmp.compare(store, store, "allocation")}
    assert sorted(cells) == ["curious", "muvfa-random"]
    assert (cells["curious"].seeds, cells["muvfa-random"].seeds) == (10, 5)
    assert all(c.bitwise for c in cells.values())
