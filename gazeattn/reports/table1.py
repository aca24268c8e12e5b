"""Table I: the gaze models' scores on all test frames and on driving frames, one row per `gazeattn test` run."""

from __future__ import annotations

from pathlib import Path

from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.runs import read_table1_row, table1_markdown, table1_row_file, write_table1_csv


def table1(runs: list[str] | None = None, out: str = "reports/table1.md") -> str:
    """Collect the Table I rows of several `gazeattn test` runs (folders or table1_row.csv files) into `out` (.md and .csv).

    Args:
        runs: run folders (searched for the newest table1_row.csv) or the CSV files themselves, in table order.
        out: the Markdown file to write; the CSV goes beside it with the suffix .csv.
    """
    if not runs:
        raise DataError("--runs", "give at least one run folder or table1_row.csv")
    rows = [read_table1_row(table1_row_file(Path(run))) for run in runs]
    out = Path(out)
    text = table1_markdown(rows)
    with atomic_path(out) as tmp:
        tmp.write_text("Table I: gaze prediction on the test episodes\n\n" + text)
    write_table1_csv(out.with_suffix(".csv"), rows)
    print(text, end="")
    return text
