"""Table II: the agents' test errors, mean and std over seeds, from the rows `gazeattn test` writes per run.

Besides the paper's columns: the per-task MAE and the MAE of each command's test frames (follow, left, right,
straight); rows of older runs without per-command columns give n/a there.

Each agent against raw (and dual against dual_raw, the capacity control, where both ran): the relative
difference of the mean MSE and MAE with its 95% interval, the probability of improvement over raw and the
verdict on the paper's claim for the agent (`CLAIMS`), all from gazeattn.stats.compare. The interval is
the t interval over seeds of each seed's mean test error (Welch's; paired where both agents ran the same seeds,
since a seed fixes the training order: seed k of both saw the same batches), each seed's mean taken over its
test frames (`test_frames.npz`) where every run kept them, else the rows' per-seed scalars (the table says so).
With fewer than 3 seeds a side the verdict is "too few seeds" (docs/statistics.md: below that no interval
here holds its 95%); one seed on each side shows the frames' interval alone, no verdict; with one seed on one
side only, no interval. The probability of improvement: rliable's definition, re-implemented
(gazeattn.stats.improvement; rliable is not a dependency)."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gazeattn import ownership
from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.metrics.control import TASKS
from gazeattn.reports.blind import BLIND_AGENTS, blind_rows
from gazeattn.runs import (
    ALL_TOWNS,
    TABLE2_COMMANDS,
    TABLE2_ROW,
    TEST_FRAMES,
    read_table2_rows,
    read_test_frames,
    run_val_files,
)
from gazeattn.runs import TABLE2_METRICS as METRICS
from gazeattn.stats import TOO_FEW, Comparison, claim_words, compare

# the paper's row order, the capacity control, then the image-blind floor; others follow by name
AGENT_ORDER = ("raw", "baseline", "hard", "soft", "dual", "dual_raw",  # the paper's, then the other gaze methods
               "gmd", "agil", "visarl", "cgl", "gabril", "gril", *BLIND_AGENTS)
REFERENCE = "raw"
# the paper's claim about each agent's MAE against raw's (Section V-B); an agent without one is asked "below"
CLAIMS = {"baseline": "above", "hard": "close", "soft": "no_gain", "dual": "below"}
MARGIN = 0.10  # of the "close" (equivalence) and "no_gain" (non-superiority) claims: 10% of raw's error
CONTROL = ("dual", "dual_raw")  # the capacity control: the dual net with raw frames on both stacks
FRAME_ERRORS = {"mae": "ae", "mse": "se"}  # Table II's metric -> its per-frame array in test_frames.npz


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
            row["run"] = str(path.parent)  # where its test frames are
            latest[(str(row["agent"]), str(row["seed"]), str(row["town"]))] = row
    return list(latest.values())


def in_agent_order(agents: Iterable[str]) -> list[str]:
    """The distinct agent names in Table II's order (AGENT_ORDER), others after them by name."""
    return sorted(set(agents), key=lambda a: (AGENT_ORDER.index(a) if a in AGENT_ORDER else len(AGENT_ORDER), a))


def summarise(rows: Sequence[Mapping[str, object]], town: str = ALL_TOWNS) -> list[dict[str, object]]:
    """Per agent: seeds, and mean and std (over seeds, ddof 1; 0 for one seed) of every metric, on the rows of
    one town ("all": the whole test split); a metric a row lacks (an older run's) counts as NaN."""
    rows = [r for r in rows if r.get("town", ALL_TOWNS) == town]
    agents = in_agent_order(str(r["agent"]) for r in rows)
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


@dataclass(frozen=True)
class Against:
    """Agent a against agent b on one metric: the comparison (None: no interval, `reason` says why), the claim."""

    a: str
    b: str
    metric: str
    claim: str
    comparison: Comparison | None
    reason: str = ""
    change: float = math.nan  # (mean_a - mean_b) / mean_b of the seeds' rows, where no interval could be made

    @property
    def claim_words(self) -> str:
        """The claim in words with its margin, e.g. 'within ±10% of raw (equivalence)'."""
        return claim_words(self.claim, self.b, MARGIN)

    def cell(self) -> str:
        """The relative difference and its interval ('-23.3% [-30.1%, -15.2%]'; † for per-seed scalars only)."""
        if self.comparison is None:
            return "n/a" if math.isnan(self.change) else f"{100 * self.change:+.1f}% (no interval: {self.reason})"
        mark = {"seeds": " †", "items": " (frames only)"}.get(self.comparison.level, "")
        return self.comparison.cell() + mark + (" paired" if self.comparison.paired_seeds else "")

    def poi(self) -> str:
        """P(a's error below b's): over seeds, or over frames for one run each (then marked 'frames')."""
        c = self.comparison
        if c is None:
            return "n/a"
        return f"{c.prob_improvement:.2f}" + (" (frames)" if c.level == "items" else "")

    def verdict(self) -> str:
        """'<claim>: <verdict>', or the claim with n/a."""
        return f"{self.claim_words}: {self.comparison.verdict if self.comparison else 'n/a'}"


def _seed_runs(rows: Sequence[Mapping[str, object]], agent: str) -> list[Mapping[str, object]]:
    """An agent's whole-split rows, one per seed, in seed order."""
    return sorted((r for r in rows if r["agent"] == agent and r.get("town", ALL_TOWNS) == ALL_TOWNS),
                  key=lambda r: str(r["seed"]))


def _frames(row: Mapping[str, object], key: str, cache: dict[str, dict]) -> np.ndarray | None:
    """The per-frame errors `key` ("ae" or "se") of a row's run, or None where it kept none."""
    run = row.get("run")
    if run is None or not (Path(str(run)) / TEST_FRAMES).is_file():
        return None
    if str(run) not in cache:
        cache[str(run)] = read_test_frames(str(run))
    return cache[str(run)][key]


def seed_values(rows: Sequence[Mapping[str, object]], agent: str, metric: str = "mae",
                frames: dict[str, dict] | None = None) -> list[np.ndarray] | np.ndarray:
    """An agent's `metric` on the whole test split as gazeattn.stats takes a group: each seed's test frames
    (test_frames.npz) where every run kept them, else the rows' per-seed scalars; `frames`: a cache of the files."""
    cache = {} if frames is None else frames
    runs = _seed_runs(rows, agent)
    items = [_frames(r, FRAME_ERRORS[metric], cache) for r in runs]
    if runs and all(x is not None for x in items):
        return items
    return np.array([float(r[metric]) for r in runs])


def against(rows: Sequence[Mapping[str, object]], a: str, b: str = REFERENCE, metric: str = "mae",
            claim: str | None = None, frames: dict[str, dict] | None = None) -> Against:
    """Agent a against agent b on `metric` (mae or mse) over the rows of the whole test split; `claim`: default the
    paper's for a against raw (`CLAIMS`), else "below"; `frames`: a cache of the runs' test frames."""
    claim = claim or (CLAIMS.get(a, "below") if b == REFERENCE else "below")
    cache = {} if frames is None else frames
    runs_a, runs_b = _seed_runs(rows, a), _seed_runs(rows, b)
    scalars = [np.array([float(r[metric]) for r in runs]) for runs in (runs_a, runs_b)]
    change = (scalars[0].mean() / scalars[1].mean() - 1.0) if runs_a and runs_b and scalars[1].mean() else math.nan
    groups = [seed_values(rows, agent, metric, cache) for agent in (a, b)]
    per_frame = all(isinstance(g, list) for g in groups)
    n_a, n_b = len(runs_a), len(runs_b)
    if not (n_a and n_b) or np.isnan(scalars[0]).any() or np.isnan(scalars[1]).any():
        return Against(a, b, metric, claim, None, "no rows", change)
    if n_a == n_b == 1 and per_frame:
        values = groups
    elif min(n_a, n_b) >= 2:
        values = groups if per_frame else scalars
    else:
        few = ", ".join(f"{n} seed of {name}" for name, n in ((a, n_a), (b, n_b)) if n < 2)
        return Against(a, b, metric, claim, None, few, change)
    # the same seeds on both sides (each seed's training order shared): seed k of a with seed k of b
    paired = n_a == n_b >= 2 and [r["seed"] for r in runs_a] == [r["seed"] for r in runs_b]
    c = compare(f"{a} vs {b} {metric}", *values, claim=claim, margin=MARGIN, items="test frames",
                paired_seeds=paired, items_verdict=False)
    return Against(a, b, metric, claim, c, change=change)


def comparisons(rows: Sequence[Mapping[str, object]]) -> dict[str, dict[str, Against]]:
    """Table II's comparisons: every agent but raw and the image-blind ones against raw, {agent: {mse, mae}}, and
    "dual vs dual_raw" (the capacity control) where both ran."""
    agents = {str(r["agent"]) for r in rows if r.get("town", ALL_TOWNS) == ALL_TOWNS}
    frames: dict[str, dict] = {}
    out: dict[str, dict[str, Against]] = {}
    if REFERENCE in agents:
        for e in summarise(rows):
            agent = str(e["agent"])
            if agent != REFERENCE and agent not in BLIND_AGENTS:
                out[agent] = {m: against(rows, agent, REFERENCE, m, frames=frames) for m in ("mse", "mae")}
    if set(CONTROL) <= agents:
        out[" vs ".join(CONTROL)] = {m: against(rows, *CONTROL, m, "below", frames) for m in ("mse", "mae")}
    return out


def blind_fraction(entry: Mapping[str, object], blind: Mapping[str, object]) -> float:
    """An agent's mean test MAE as a fraction of the image-blind predictor's."""
    return float(entry["mae_mean"]) / float(blind["mae_mean"])


def held_out_files(rows: Sequence[Mapping[str, object]]) -> int:
    """The training files the agents of `rows` held out for validation (their runs' `val_files`), so that the
    image-blind floor is fit on the frames they trained on; a DataError where their runs differ."""
    counts = {str(r["run"]): run_val_files(r["run"]) for r in rows if r.get("run")}
    if len(set(counts.values())) > 1:
        listed = ", ".join(f"{run}: {n}" for run, n in sorted(counts.items()))
        raise DataError(next(iter(counts)), f"data.init_args.val_files differs between the agents' runs ({listed})")
    return next(iter(counts.values()), 0)


def blind_table_rows(cil_root: str | Path, speed_factor: float = 25.0, train_files: int | None = None,
                     hold_out: int = 0) -> list[dict[str, object]]:
    """Table II rows of the image-blind predictors (gazeattn.reports.blind; fit on the training split less its
    `hold_out` validation files, its first `train_files` files where given): the whole test split and each town."""
    rows = blind_rows(cil_root, speed_factor=speed_factor, train_files=train_files, hold_out=hold_out)
    return [{k: v for k, v in r.items() if k != "frames"} for r in rows]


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


def markdown(table: Sequence[Mapping[str, object]], versus: Mapping[str, Mapping[str, Against]] | None = None) -> str:
    """Table II as Markdown: MSE and MAE as mean ± std over seeds, each against the raw agent (relative difference
    and 95% interval, P(MAE below raw's), the verdict on the paper's claim: `versus`, from `comparisons`), per-task
    MAE, per-command MAE; then the capacity control and a note on the intervals."""
    versus = versus or {}
    blind = next((e for e in table if e["agent"] == BLIND_AGENTS[0]), None)
    head = ["Agent", "seeds", "Multi-Task MSE (↓)", "Multi-Task MAE (↓)", "MSE vs raw", "MAE vs raw",
            "P(MAE < raw)", "MAE verdict", *(["MAE / blind"] if blind else []), *(f"MAE {t}" for t in TASKS),
            *(f"MAE {c}" for c in TABLE2_COMMANDS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in table:
        def pm(field: str, e=e) -> str:
            mean, std = float(e[f"{field}_mean"]), float(e[f"{field}_std"])
            return "n/a" if math.isnan(mean) else f"{mean:.4f} ± {std:.4f}"

        mine = versus.get(str(e["agent"]))
        vs = ([mine["mse"].cell(), mine["mae"].cell(), mine["mae"].poi(), mine["mae"].verdict()] if mine
              else ["—"] * 4)
        cells = [str(e["agent"]), str(e["seeds"]), pm("mse"), pm("mae"), *vs,
                 *([f"{blind_fraction(e, blind):.2f}x"] if blind else []), *(pm(f"mae_{t}") for t in TASKS),
                 *(pm(f"mae_{c}") for c in TABLE2_COMMANDS)]
        lines.append("| " + " | ".join(cells) + " |")
    control = versus.get(" vs ".join(CONTROL))
    if control:
        head = ["Comparison", "seeds", "MSE", "MAE", "P(MAE lower)", "MAE verdict"]
        seeds = " vs ".join(str(next((e["seeds"] for e in table if e["agent"] == a), 0)) for a in CONTROL)
        lines += ["", "Capacity control: dual against dual_raw (the same net, raw frames on both stacks)", "",
                  "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
                  "| " + " | ".join([" vs ".join(CONTROL), seeds, control["mse"].cell(), control["mae"].cell(),
                                     control["mae"].poi(), control["mae"].verdict()]) + " |"]
    if versus:
        lines += ["", _note(versus)]
    return "\n".join(lines) + "\n"


def _note(versus: Mapping[str, Mapping[str, Against]]) -> str:
    """How the comparisons were made, and which fell back to per-seed scalars or to frames alone."""
    levels: dict[str, list[str]] = {}
    for name, pair in versus.items():
        c = pair["mae"].comparison
        if c is not None:
            levels.setdefault(c.level, []).append(name)
    note = ("vs raw: (agent − raw) / raw of the mean over seeds, with its 95% interval: the t interval over seeds "
            "of each seed's mean test error (over its test frames, test_frames.npz), on the log of the ratio of "
            "means (Welch's; paired, and marked so, where both ran the same seeds: a seed fixes the training "
            "order); this interval covers 94-97% at 3-20 seeds in simulation (docs/statistics.md). P(MAE < raw): "
            "the probability of improvement over seeds, the chance that a seed of the agent has a lower MAE than "
            "a seed of raw, computed as rliable defines it (re-implemented in gazeattn.stats.improvement; rliable "
            "is not a dependency). The verdict reads the interval (gazeattn.stats.verdicts) on the paper's claim "
            f"for the agent: dual below raw, hard within ±{MARGIN:.0%} of raw (an equivalence test), soft no gain "
            f"larger than {MARGIN:.0%} over raw (a non-superiority test: a smaller gain still supports it), "
            f"baseline above raw; other agents below raw. Fewer than 3 seeds a side: \"{TOO_FEW}\".")
    if "seeds" in levels:
        note += (" † per-seed scalars only (one level): a run on one side has no test_frames.npz (tested before "
                 f"per-frame errors were kept): {', '.join(levels['seeds'])}.")
    if "items" in levels:
        note += (f" One seed each ({', '.join(levels['items'])}): the interval resamples the test frames alone "
                 f"(frames only), and P is over frames; it holds no seed-to-seed spread, so no verdict: "
                 f"\"{TOO_FEW}\".")
    return note


def write_table(rows: Sequence[Mapping[str, object]], out: Path,
                versus: Mapping[str, Mapping[str, Against]] | None = None) -> str:
    """Write Table II of the rows (mean ± std over seeds and the comparisons against raw, `versus` or computed
    here, on the whole test split; then per town where the rows have towns) as `out` (Markdown) and the
    whole-split table's CSV beside it; returns the Markdown."""
    table = summarise(rows)
    versus = comparisons(rows) if versus is None else versus
    text = markdown(table, versus)
    if towns_of(rows):
        text += "\nPer town (the training town and the new one apart):\n\n" + markdown_towns(rows)
    out = Path(out)
    with atomic_path(out) as tmp:
        tmp.write_text("Table II: test set prediction errors of the driving agents (mean ± std over seeds)\n\n" + text)
    fields = ["agent", "seeds", "seed_list", *(f"{m}_{s}" for m in METRICS for s in ("mean", "std")), *CSV_VERSUS]
    with atomic_path(out.with_suffix(".csv")) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows({**e, **_csv_versus(versus.get(str(e["agent"])))} for e in table)
    return text


# the comparison against raw in the CSV: relative difference, its interval, P(improvement), verdict, level
CSV_VERSUS = (*(f"{m}_vs_raw{s}" for m in ("mse", "mae") for s in ("", "_low", "_high")),
              "mae_poi_vs_raw", "mae_claim_vs_raw", "mae_verdict_vs_raw", "interval_level")


def _csv_versus(pair: Mapping[str, Against] | None) -> dict[str, object]:
    out: dict[str, object] = dict.fromkeys(CSV_VERSUS, "")
    if not pair:
        return out
    for m in ("mse", "mae"):
        c = pair[m].comparison
        if c is not None:
            out.update({f"{m}_vs_raw": c.rel_diff, f"{m}_vs_raw_low": c.rel_low, f"{m}_vs_raw_high": c.rel_high})
    c = pair["mae"].comparison
    out["mae_claim_vs_raw"] = pair["mae"].claim
    if c is not None:
        out.update({"mae_poi_vs_raw": c.prob_improvement, "mae_verdict_vs_raw": c.verdict, "interval_level": c.level})
    return out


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
    ownership.folder_for(out, "gazeattn table2")
    if not runs:
        raise DataError("runs", "give at least one run folder")
    rows = collect(runs)
    if cil_root is not None:
        rows += blind_table_rows(cil_root, speed_factor, hold_out=held_out_files(rows))
    text = write_table(rows, out)
    print(text, end="")
    return text
