"""Table I: the gaze models' scores on all test frames and on driving frames, one row per `gazeattn test` run."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from gazeattn.errors import DataError
from gazeattn.io import atomic_path

ROW_FILE = "table1_row.csv"
# (csv column, Markdown header); the first five are the paper's Table I, the rest the other metrics
COLUMNS = (
    ("model", "Network"),
    ("kld", "D_KL all (↓)"),
    ("cc", "CC all (↑)"),
    ("kld_driving", "D_KL driving (↓)"),
    ("cc_driving", "CC driving (↑)"),
    ("nss", "NSS all"),
    ("sim", "SIM all"),
    ("ig", "IG all (bits)"),
    ("auc", "AUC-J all"),
    ("nss_driving", "NSS driving"),
    ("sim_driving", "SIM driving"),
    ("ig_driving", "IG driving (bits)"),
    ("auc_driving", "AUC-J driving"),
    ("frames", "frames"),
    ("driving_frames", "driving frames"),
)
FIELDS = tuple(name for name, _ in COLUMNS)


COUNTS = ("frames", "driving_frames")


def _cell(value: object, count: bool = False) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        return f"{value:.0f}" if count else f"{value:.3f}"
    return str(value)


def markdown(rows: Sequence[Mapping[str, object]]) -> str:
    """Rows (dicts over FIELDS) -> a Markdown table, numbers with 3 decimals."""
    lines = ["| " + " | ".join(h for _, h in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell(row.get(f, float("nan")), f in COUNTS) for f in FIELDS) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, rows: Sequence[Mapping[str, object]]) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, float("nan")) for k in FIELDS})


def write_row(folder: str | Path, row: Mapping[str, object]) -> Path:
    """Write one model's Table I row as `folder/table1_row.csv` and `.md` (atomically); returns the CSV path."""
    folder = Path(folder)
    _write_csv(folder / ROW_FILE, [row])
    with atomic_path(folder / "table1_row.md") as tmp:
        tmp.write_text(markdown([row]))
    return folder / ROW_FILE


def row_file(run: Path) -> Path:
    """The table1_row.csv of a run: the file itself, the run folder's own, or the newest below it."""
    if run.is_file():
        return run
    if not run.is_dir():
        raise DataError(run, "no such run folder or table1_row.csv")
    if (run / ROW_FILE).is_file():
        return run / ROW_FILE
    found = sorted(run.rglob(ROW_FILE), key=lambda p: p.stat().st_mtime)
    if not found:
        raise DataError(run, f"no {ROW_FILE} inside (run `gazeattn test` on this model first)")
    return found[-1]


def read_row(path: str | Path) -> dict[str, object]:
    """One row from a `table1_row.csv` (numbers as floats); DataError naming the file and the missing field."""
    path = Path(path)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if len(rows) != 1:
        raise DataError(path, f"expected one data row, found {len(rows)}")
    row = rows[0]
    for field in ("model", "kld", "cc", "kld_driving", "cc_driving"):
        if field not in row:
            raise DataError(path, f"missing column {field!r}")
    out: dict[str, object] = {"model": row["model"]}
    for field in FIELDS[1:]:
        try:
            out[field] = float(row.get(field) or "nan")
        except ValueError:
            raise DataError(path, f"column {field!r} is not a number: {row[field]!r}") from None
    return out


def table1(runs: list[str] | None = None, out: str = "reports/table1.md") -> str:
    """Collect the Table I rows of several `gazeattn test` runs (folders or table1_row.csv files) into `out` (.md and .csv).

    Args:
        runs: run folders (searched for the newest table1_row.csv) or the CSV files themselves, in table order.
        out: the Markdown file to write; the CSV goes beside it with the suffix .csv.
    """
    if not runs:
        raise DataError("--runs", "give at least one run folder or table1_row.csv")
    rows = [read_row(row_file(Path(run))) for run in runs]
    out = Path(out)
    text = markdown(rows)
    with atomic_path(out) as tmp:
        tmp.write_text("Table I: gaze prediction on the test episodes\n\n" + text)
    _write_csv(out.with_suffix(".csv"), rows)
    print(text, end="")
    return text
