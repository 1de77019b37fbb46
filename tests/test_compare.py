"""`curious-bench compare`: bitwise where the bits agree; otherwise an equivalence test per cell
on final success and AUC that passes a small difference and fails a large one. Uses copies of
the committed quick store (no training)."""

import pathlib
import shutil
import sqlite3

import pytest

from curious_bench import cli
from curious_bench import compare as cmp

QUICK = pathlib.Path(__file__).parents[1] / "leaderboard" / "quick" / "results.sqlite"
CELL = ("quick", 3, "ModularFetch-1A15D-v2", "curious")  # 5 seeds, 10 epochs


def _copy_shifting(tmp_path, shift_for_seed, epochs="1=1") -> str:
    """A copy of the quick store where CELL's mean eval success is shifted by
    `shift_for_seed(seed)` in the epochs `epochs` selects (SQL on e.epoch)."""
    path = tmp_path / f"copy{len(list(tmp_path.iterdir()))}.sqlite"
    shutil.copy(QUICK, path)
    con = sqlite3.connect(path)
    rows = con.execute("SELECT trial_id, seed FROM trials WHERE protocol = ? AND "
                       "protocol_version = ? AND task = ? AND agent = ?", CELL).fetchall()
    assert len(rows) == 5
    old = con.execute("PRAGMA user_version").fetchone()[0] < 3  # the committed store: schema 1
    column = cmp.OLD_COLUMNS["eval_success_mean"] if old else "eval_success_mean"
    for tid, seed in rows:
        con.execute(f"UPDATE epochs SET {column} = {column} + ? WHERE trial_id = ? AND {epochs}",
                    [shift_for_seed(seed), tid])
    con.commit()
    con.close()
    return str(path)


def _cell(cells):
    (cell,) = [c for c in cells if (c.protocol, c.version, c.task, c.agent) == CELL]
    return cell


def test_a_store_against_itself_is_bitwise_everywhere(capsys):
    assert cli.main(["compare", str(QUICK), str(QUICK), "--protocol", "quick",
                     "--bitwise"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].endswith("0 consistent within +-0.1, 0 different, 0 undecided")
    assert all(line.endswith(": bitwise") for line in out[:-1])


def test_a_small_difference_is_consistent_and_a_large_one_is_not(tmp_path, capsys):
    # Seeds differing by a few hundredths either way, in one epoch: not bitwise, consistent.
    small = _copy_shifting(tmp_path, lambda s: (-1) ** s * 0.02 * (s + 1), "epoch = 5")
    cell = _cell(cmp.compare(str(QUICK), small, "quick"))
    assert not cell.bitwise and cell.differing_epochs == 5
    assert cell.largest[0] == pytest.approx(0.10)
    assert cell.consistent(0.1)
    assert cli.main(["compare", str(QUICK), small, "--protocol", "quick"]) == 0
    assert cli.main(["compare", str(QUICK), small, "--protocol", "quick", "--bitwise"]) == 1
    capsys.readouterr()
    # Every seed 0.3 better in every epoch: final and AUC both shifted, far outside the band.
    large = _copy_shifting(tmp_path, lambda s: 0.3 + 0.01 * s)
    cell = _cell(cmp.compare(str(QUICK), large, "quick"))
    final, auc = cell.measures
    assert final.low > 0.25 and auc.low > 0.25 and not cell.consistent(0.1)
    assert cli.main(["compare", str(QUICK), large, "--protocol", "quick"]) == 1
    line = [ln for ln in capsys.readouterr().out.splitlines() if "1A15D-v2 curious:" in ln][0]
    assert "50 epochs differ" in line and line.endswith("different: outside +-0.1")
    assert cell.verdict(0.1) == cmp.DIFFERENT
    # A wide margin the user chose is taken as given.
    assert cell.consistent(0.5)


def test_too_few_seeds_is_undecided_with_the_seeds_that_would_decide(tmp_path, capsys):
    # Seeds spread +-0.1 about no difference: the CIs cross the band's edge; exit 0.
    spread = _copy_shifting(tmp_path, lambda s: (-1) ** s * 0.12, "1=1")
    cell = _cell(cmp.compare(str(QUICK), spread, "quick"))
    assert cell.verdict(0.1) == cmp.UNDECIDED
    final = cell.measures[0]
    need = final.seeds_for(0.1)
    assert need is not None and need > cell.seeds
    def half(n):
        return cmp.sps.t.ppf(0.95, n - 1) * final.sd / n ** 0.5

    assert abs(final.mean) + half(need) < 0.1 <= abs(final.mean) + half(need - 1)  # the fewest
    assert cli.main(["compare", str(QUICK), spread, "--protocol", "quick"]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "1A15D-v2 curious:" in ln][0]
    assert "undecided at +-0.1" in line and f"about {need} seeds" in line
    # a mean difference at least the margin: no number of seeds would show it
    assert cmp.Measure("x", 0.15, 0.0, 0.3, 0.1, 5).seeds_for(0.1) is None


def test_bad_inputs_are_one_line(tmp_path, capsys):
    assert cli.main(["compare", str(QUICK), str(tmp_path / "none.sqlite")]) == 2
    assert f"no results store at {tmp_path / 'none.sqlite'}" in capsys.readouterr().err
    # '?', '#' and '%' in a name are part of the path, not the URI's query (which would open,
    # or create, "a" read-write and lose mode=ro)
    odd = tmp_path / "a?b#c%d.sqlite"
    shutil.copy(QUICK, odd)
    assert cli.main(["compare", str(QUICK), str(odd), "--bitwise"]) == 0
    assert not (tmp_path / "a").exists()
    capsys.readouterr()
    assert cli.main(["compare", str(QUICK), str(QUICK), "--margin", "0"]) == 2
    assert "--margin must be in (0, 1)" in capsys.readouterr().err
    assert cli.main(["compare", str(QUICK), str(QUICK), "--protocol", "nope"]) == 2
    assert "share no finished trial of protocol 'nope'" in capsys.readouterr().err


def test_a_protocols_seed_groups_are_compared_as_one_set_of_seeds():
    """allocation's 10 seeds per agent ran as two 5-seed cells: one comparison of 10 seeds."""
    store = str(QUICK.parents[1] / "allocation" / "results.sqlite")
    cells = cmp.compare(store, store, "allocation")
    assert sorted(c.agent for c in cells) == ["curious", "inverse-competence", "muvfa-random"]
    assert all(c.seeds == 10 and c.bitwise for c in cells)
