"""Table II: the agents' test errors, mean and std over seeds, from the rows `gazeattn test` writes per run.

Besides the paper's columns: the per-task MAE and the MAE of each command's test frames (follow, left, right,
straight); rows of older runs without per-command columns give n/a there."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.metrics.control import TASKS
from gazeattn.reports.blind import BLIND_AGENTS, blind_rows
from gazeattn.runs import ALL_TOWNS, TABLE2_COMMANDS, TABLE2_ROW, read_table2_rows
from gazeattn.runs import TABLE2_METRICS as METRICS

# the paper's row order, the capacity control, then the image-blind floor; others follow by name
AGENT_ORDER = ("raw", "baseline", "hard", "soft", "dual", "dual_raw", *BLIND_AGENTS)


def collect(runs: Sequence[Path]) -> list[dict[str, object]]:
    """Every run row under the given folders (recursively) or CSV files; the newest wins per (agent, seed, town)."""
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
    latest: dict[tuple[str, str, str], dict[str, object]] = {}
    for path in sorted(set(files), key=lambda p: p.stat().st_mtime):
        for row in read_table2_rows(path):
            latest[(str(row["agent"]), str(row["seed"]), str(row["town"]))] = row
    return list(latest.values())


def summarise(rows: Sequence[Mapping[str, object]], town: str = ALL_TOWNS) -> list[dict[str, object]]:
    """Per agent: seeds, and mean and std (over seeds, ddof 1; 0 for one seed) of every metric, on the rows of
    one town ("all": the whole test split); a metric a row lacks (an older run's) counts as NaN."""
    rows = [r for r in rows if r.get("town", ALL_TOWNS) == town]
    agents = sorted({str(r["agent"]) for r in rows},
                    key=lambda a: (AGENT_ORDER.index(a) if a in AGENT_ORDER else len(AGENT_ORDER), a))
    table = []
    for agent in agents:
        mine = sorted((r for r in rows if r["agent"] == agent), key=lambda r: str(r["seed"]))  # order-free sums
        entry: dict[str, object] = {"agent": agent, "seeds": len(mine),
                                    "seed_list": " ".join(sorted(str(r["seed"]) for r in mine))}
        for field in METRICS:
            values = np.array([float(r.get(field, math.nan)) for r in mine], dtype=np.float64)
            entry[f"{field}_mean"] = float(values.mean())
            entry[f"{field}_std"] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
        table.append(entry)
    return table


def blind_fraction(entry: Mapping[str, object], blind: Mapping[str, object]) -> float:
    """An agent's mean test MAE as a fraction of the image-blind predictor's."""
    return float(entry["mae_mean"]) / float(blind["mae_mean"])


def blind_table_rows(cil_root: str | Path, speed_factor: float = 25.0) -> list[dict[str, object]]:
    """Table II rows of the image-blind predictors (gazeattn.reports.blind): the whole test split and each town."""
    return [{k: v for k, v in r.items() if k != "frames"} for r in blind_rows(cil_root, speed_factor=speed_factor)]


def towns_of(rows: Sequence[Mapping[str, object]]) -> list[str]:
    """The towns the rows give errors for, besides the whole split."""
    return sorted({str(r.get("town", ALL_TOWNS)) for r in rows} - {ALL_TOWNS})


def markdown_towns(rows: Sequence[Mapping[str, object]]) -> str:
    """Table II per town: each agent's test MSE and MAE (mean ± std over seeds) on every town and on all."""
    towns = [*towns_of(rows), ALL_TOWNS]
    tables = {t: {str(e["agent"]): e for e in summarise(rows, t)} for t in towns}
    head = ["Agent", *(f"{m} {t}" for t in towns for m in ("MSE", "MAE"))]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for agent in tables[ALL_TOWNS]:
        cells = [agent]
        for t in towns:
            e = tables[t].get(agent)
            cells += [f"{e[f'{m}_mean']:.4f} ± {e[f'{m}_std']:.4f}" if e else "n/a" for m in ("mse", "mae")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown(table: Sequence[Mapping[str, object]]) -> str:
    """Table II as Markdown: MSE and MAE as mean ± std over seeds, the change against the raw agent, per-task MAE,
    per-command MAE."""
    raw = next((e for e in table if e["agent"] == "raw"), None)
    blind = next((e for e in table if e["agent"] == BLIND_AGENTS[0]), None)
    head = ["Agent", "seeds", "Multi-Task MSE (↓)", "Multi-Task MAE (↓)", "MSE vs raw", "MAE vs raw",
            *(["MAE / blind"] if blind else []), *(f"MAE {t}" for t in TASKS), *(f"MAE {c}" for c in TABLE2_COMMANDS)]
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
                 *([f"{blind_fraction(e, blind):.2f}x"] if blind else []), *(pm(f"mae_{t}") for t in TASKS),
                 *(pm(f"mae_{c}") for c in TABLE2_COMMANDS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_table(rows: Sequence[Mapping[str, object]], out: Path) -> str:
    """Write Table II of the rows (mean ± std over seeds, whole test split; then per town where the rows have
    towns) as `out` (Markdown) and the whole-split table's CSV beside it; returns the Markdown."""
    table = summarise(rows)
    text = markdown(table)
    if towns_of(rows):
        text += "\nPer town (the training town and the new one apart):\n\n" + markdown_towns(rows)
    out = Path(out)
    with atomic_path(out) as tmp:
        tmp.write_text("Table II: test set prediction errors of the driving agents (mean ± std over seeds)\n\n" + text)
    fields = ["agent", "seeds", "seed_list", *(f"{m}_{s}" for m in METRICS for s in ("mean", "std"))]
    with atomic_path(out.with_suffix(".csv")) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(table)
    return text


def table2(runs: list[Path] | None = None, out: Path = Path("reports/table2.md"), cil_root: Path | None = None,
           speed_factor: float = 25.0) -> str:
    """Collect the Table II rows of the agents' `gazeattn test` runs into `out` (.md and .csv), mean ± std over seeds.

    Args:
        runs: folders searched recursively for table2_row.csv (e.g. lightning_logs/agents), or the CSV files.
        out: the Markdown file to write; the CSV goes beside it with the suffix .csv.
        cil_root: the CoRL2017 folder the agents trained and were tested on: adds the image-blind rows
            (per-command mean of the training targets; the same with the speed input copied) and each
            agent's MAE as a fraction of the first.
        speed_factor: the agents' speed scaling (for the blind rows).
    """
    if not runs:
        raise DataError("runs", "give at least one run folder")
    rows = collect(runs)
    if cil_root is not None:
        rows += blind_table_rows(cil_root, speed_factor)
    text = write_table(rows, out)
    print(text, end="")
    return text
