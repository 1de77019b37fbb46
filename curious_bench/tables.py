"""The one CSV and Markdown table writer of the leaderboard and the scaling tables."""

from __future__ import annotations

import csv
import io
from typing import Iterable, Sequence


def csv_text(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    """A CSV document: the header, then one line per row ("\\n" line ends)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue()


def markdown_table(header: Sequence[str], rows: Iterable[Sequence]) -> list[str]:
    """A Markdown table as lines: header, rule, one line per row of already formatted cells."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows)]


def compact_table(header: Sequence[str], rows: Iterable[Sequence], columns: Sequence[str],
                  csv_name: str) -> list[str]:
    """A wide table as a reader compares it first, to fit a page: only `columns` of `header`;
    of those, one whose value is the same in every row (the device, the physics) is one line
    above the table instead of a column; the rest of the columns are in `csv_name`, linked.

    Args:
      header: the full table's column names.
      rows: its rows, already formatted, in `header`'s order.
      columns: the names of the columns to show (a subset of `header`).
      csv_name: the CSV beside the page that holds every column.
    """
    rows = [list(r) for r in rows]
    index = [header.index(c) for c in columns]
    same = [i for i in index if len(rows) > 1 and len({str(r[i]) for r in rows}) == 1]
    shown = [i for i in index if i not in same]
    lines = [f"{'; '.join(f'{header[i]}: {rows[0][i]}' for i in same)} (every row)."
             if same else "", ""]
    lines += markdown_table([header[i] for i in shown], ([r[i] for i in shown] for r in rows))
    rest = [header[i] for i in range(len(header)) if i not in index]
    lines += ["", f"Every number of this table{', and ' + ', '.join(rest) if rest else ''}: "
                  f"[{csv_name}]({csv_name})."]
    return lines if same else lines[2:]
