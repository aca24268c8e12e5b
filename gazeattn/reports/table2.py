"""Table II: the agents' test errors, mean and std over seeds, from the rows `gazeattn test` writes per run."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.metrics.control import TASKS
from gazeattn.runs import TABLE2_METRICS as METRICS
from gazeattn.runs import TABLE2_ROW, read_table2_rows

AGENT_ORDER = ("raw", "baseline", "hard", "soft", "dual")  # the paper's row order; others follow by name


def collect(runs: Sequence[Path]) -> list[dict[str, object]]:
    """Every run row under the given folders (recursively) or CSV files; the newest row wins per (agent, seed)."""
    files: list[Path] = []
    for run in map(Path, runs):
        if run.is_file():
            files.append(run)
        elif run.is_dir():
            found = list(run.rglob(TABLE2_ROW))
            if not found:
                raise DataError(run, f"no {TABLE2_ROW} inside (run `gazeattn test` on the agents first)")
            files += found
        else:
            raise DataError(run, "no such run folder or table2_row.csv")
    latest: dict[tuple[str, str], dict[str, object]] = {}
    for path in sorted(set(files), key=lambda p: p.stat().st_mtime):
        for row in read_table2_rows(path):
            latest[(str(row["agent"]), str(row["seed"]))] = row
    return list(latest.values())


def summarise(rows: Sequence[Mapping[str, object]]) -> list[dict[str, object]]:
    """Per agent: seeds, and mean and std (over seeds, ddof 1; 0 for one seed) of every metric."""
    agents = sorted({str(r["agent"]) for r in rows},
                    key=lambda a: (AGENT_ORDER.index(a) if a in AGENT_ORDER else len(AGENT_ORDER), a))
    table = []
    for agent in agents:
        mine = [r for r in rows if r["agent"] == agent]
        entry: dict[str, object] = {"agent": agent, "seeds": len(mine),
                                    "seed_list": " ".join(sorted(str(r["seed"]) for r in mine))}
        for field in METRICS:
            values = np.array([float(r[field]) for r in mine], dtype=np.float64)
            entry[f"{field}_mean"] = float(values.mean())
            entry[f"{field}_std"] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
        table.append(entry)
    return table


def markdown(table: Sequence[Mapping[str, object]]) -> str:
    """Table II as Markdown: MSE and MAE as mean ± std over seeds, the change against the raw agent, per-task MAE."""
    raw = next((e for e in table if e["agent"] == "raw"), None)
    head = ["Agent", "seeds", "Multi-Task MSE (↓)", "Multi-Task MAE (↓)", "MSE vs raw", "MAE vs raw",
            *(f"MAE {t}" for t in TASKS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in table:
        def pm(field: str, e=e) -> str:
            mean, std = float(e[f"{field}_mean"]), float(e[f"{field}_std"])
            return "n/a" if math.isnan(mean) else f"{mean:.4f} ± {std:.4f}"

        def rel(field: str, e=e) -> str:
            if raw is None or e is raw or not raw[f"{field}_mean"]:
                return "—"
            change = 100.0 * (float(e[f"{field}_mean"]) / float(raw[f"{field}_mean"]) - 1.0)
            return "n/a" if math.isnan(change) else f"{change:+.1f}%"

        cells = [str(e["agent"]), str(e["seeds"]), pm("mse"), pm("mae"), rel("mse"), rel("mae"),
                 *(pm(f"mae_{t}") for t in TASKS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table2(runs: list[Path], out: Path = Path("reports/table2.md")) -> str:
    """Collect the Table II rows of the agents' `gazeattn test` runs into `out` (.md and .csv), mean ± std over seeds.

    Args:
        runs: folders searched recursively for table2_row.csv (e.g. lightning_logs/agents), or the CSV files.
        out: the Markdown file to write; the CSV goes beside it with the suffix .csv.
    """
    if not runs:
        raise DataError("runs", "give at least one run folder")
    table = summarise(collect(runs))
    text = markdown(table)
    out = Path(out)
    with atomic_path(out) as tmp:
        tmp.write_text("Table II: test set prediction errors of the driving agents (mean ± std over seeds)\n\n" + text)
    fields = ["agent", "seeds", "seed_list", *(f"{m}_{s}" for m in METRICS for s in ("mean", "std"))]
    with atomic_path(out.with_suffix(".csv")) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(table)
    print(text, end="")
    return text
