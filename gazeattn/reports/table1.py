"""Table I: the gaze models' scores on all test frames and on driving frames, one row per `gazeattn test` run,
then the paper's two comparisons with 95% intervals and verdicts (gazeattn.stats):

- the intention-branched model (`reference`) against each other model tested on the same data set (the rows'
  `dataset`: a run tested on several data sets has a row per data set): KLD below, CC above theirs, on all
  frames and on driving frames;
- each model's driving frames against its traffic frames: KLD below, CC above (driving is easier).

Both read the runs' test frames (`test_scores.npz`). The `seed<k>` run folders of one folder, tested on one data
set, are one model's seeds; any other run is a model of its own. With several seeds a side, the interval is over seeds and frames (gazeattn.stats: the crossed
design where both sides scored the same frames, else a t interval over the seeds' means; driving against
traffic pairs each seed's two means); with one run a side it resamples that run's test frames alone, which
holds the frames' noise only, not the training's, so its verdict is withheld ("one run": another seed would
widen it by what is not measured). Two models that scored the same frames (named by episode and frame index)
are compared frame by frame (paired, on the frames both scored); otherwise, and for driving against traffic
(different frames), the frames of each side apart. A run without test_scores.npz (tested before the file
existed) gets n/a.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gazeattn import ownership
from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.runs import (
    TABLE1_COLUMNS,
    read_table1_row,
    read_test_scores,
    suffix_of_row,
    table1_markdown,
    table1_row_files,
    test_scores_path,
    write_table1_csv,
)
from gazeattn.stats import TOO_FEW, Comparison, compare

__all__ = ["REFERENCE", "METRICS", "Table1", "build", "markdown", "table1"]

REFERENCE = "Intention-Branched DR(eye)VE"
TEST_DATA = dict(TABLE1_COLUMNS)["dataset"]  # the data-set column's header
# (score, Table I's label, higher is better): KLD lower is better, CC higher
METRICS = (("kld", "D_KL", False), ("cc", "CC", True))
SUBSETS = ("all", "driving")
ONE_RUN = "one run"  # the verdict cell of a comparison of one run a side: the frames' noise only, withheld
Scores = Mapping[str, np.ndarray]  # one run's test_scores.npz


@dataclass
class Table1:
    """Table I's rows, each row's test frames (None: no test_scores.npz), and the comparisons: per other model
    {"<score>" / "<score>_driving": Comparison of the reference minus it, on the same test data set}, per model
    {"<score>": driving minus traffic} (absent where a side has no frames); `against_data` and `driving_data`:
    the test data set of each entry of `against` and `driving` ('': rows that name none)."""

    rows: list[dict[str, object]]
    scores: list[dict[str, np.ndarray] | None]
    reference: str = REFERENCE
    against: list[tuple[str, dict[str, Comparison], int, bool]] = field(default_factory=list)
    driving: list[tuple[str, dict[str, Comparison], int, int]] = field(default_factory=list)
    against_data: list[str] = field(default_factory=list)
    driving_data: list[str] = field(default_factory=list)


def _frame_keys(scores: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """Each frame's "episode/frame" name, or None where the run does not name its frames."""
    episode, frame, names = scores["episode"], scores["frame"], scores["episodes"]
    if len(names) == 0 or (episode < 0).any() or (frame < 0).any():
        return None
    return np.char.add(np.char.add(names[episode].astype(str), "/"), frame.astype(str))


def _matched(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """Indices into a and b of the frames both scored, in one order; None if they cannot be matched."""
    keys_a, keys_b = _frame_keys(a), _frame_keys(b)
    if keys_a is None or keys_b is None:
        return None
    _, index_a, index_b = np.intersect1d(keys_a, keys_b, return_indices=True)  # first of DDP's repeats
    return (index_a, index_b) if len(index_a) else None


def _same_frames(runs: Sequence[Scores]) -> bool:
    """Whether every run of a model scored the same named frames in the same order (its seeds on one split)."""
    keys = [_frame_keys(r) for r in runs]
    return all(k is not None and len(k) == len(keys[0]) and (k == keys[0]).all() for k in keys)


def _against(refs: Sequence[Scores], others: Sequence[Scores], name: str) -> tuple[dict[str, Comparison], int, bool]:
    """The reference minus the other model (each a list of its seeds' runs) on every score and subset; the frames
    compared (of one seed); whether paired."""
    matched = _matched(refs[0], others[0]) if _same_frames(refs) and _same_frames(others) else None
    out: dict[str, Comparison] = {}
    frames = 0
    for subset in SUBSETS:
        if matched is not None:
            ia, ib = matched
            if subset == "driving":
                keep = refs[0]["driving"][ia] & others[0]["driving"][ib]
                ia, ib = ia[keep], ib[keep]
            picks = [(ia, ib)] * max(len(refs), len(others))
        else:
            picks = [(_subset(r, subset), _subset(o, subset)) for r, o in _zip_longest(refs, others)]
        if not all(len(p) for pair in picks for p in pair):
            continue
        frames = frames or len(picks[0][0])
        suffix = "" if subset == "all" else "_driving"
        for score, label, higher in METRICS:
            a = [r[score][pick[0]] for r, pick in zip(refs, picks, strict=False)]
            b = [o[score][pick[1]] for o, pick in zip(others, picks, strict=False)]
            out[f"{score}{suffix}"] = compare(
                f"{label} {subset}: against {name}", a, b, claim="above" if higher else "below",
                higher_is_better=higher, paired=matched is not None and len(refs) == len(others),
                items="test frames", items_verdict=False)
    return out, frames, matched is not None


def _subset(scores: Scores, subset: str) -> np.ndarray:
    """Indices of a run's frames of the subset ('all' or 'driving')."""
    return np.flatnonzero(scores["driving"]) if subset == "driving" else np.arange(len(scores["kld"]))


def _zip_longest(a: Sequence[Scores], b: Sequence[Scores]) -> list[tuple[Scores, Scores]]:
    """Pairs of the two lists' runs, the shorter's first run standing in past its end (index picks only)."""
    n = max(len(a), len(b))
    return [(a[min(k, len(a) - 1)], b[min(k, len(b) - 1)]) for k in range(n)]


def _driving(runs: Sequence[Scores], name: str) -> tuple[dict[str, Comparison], int, int]:
    """Driving frames minus traffic frames of a model's seeds (each seed's two means paired) on every score; the
    frames of each (of its first seed)."""
    driving = [r["driving"].astype(bool) for r in runs]
    n_driving, n_traffic = int(driving[0].sum()), int((~driving[0]).sum())
    if not all(d.any() and (~d).any() for d in driving):
        return {}, n_driving, n_traffic
    out = {score: compare(f"{label}: {name} driving vs traffic", [r[score][d] for r, d in zip(runs, driving, strict=True)],
                          [r[score][~d] for r, d in zip(runs, driving, strict=True)], claim="above" if higher else "below",
                          higher_is_better=higher, items="test frames", paired_seeds=len(runs) > 1,
                          items_verdict=False)
           for score, label, higher in METRICS}
    return out, n_driving, n_traffic


def build(runs: Sequence[str | Path], reference: str = REFERENCE) -> Table1:
    """Read the runs' Table I rows (every test data set's of a run) and test frames, and compare them: the
    reference with each other model on the reference's first scored row of the same test data set."""
    files = [f for run in runs for f in table1_row_files(Path(run))]
    rows = [read_table1_row(f) for f in files]
    scores = [read_test_scores(f.parent, suffix_of_row(f))
              if test_scores_path(f.parent, suffix_of_row(f)).is_file() else None for f in files]
    table = Table1(rows, scores, reference)
    # (model, data set, the model's folder) -> its runs' scores: its seeds, the seed<k> folders of one folder
    seeds: dict[tuple[str, str, Path], list[Scores]] = {}
    for file, row, mine in zip(files, rows, scores, strict=True):
        if mine is not None:
            seeds.setdefault((str(row["model"]), str(row["dataset"]), model_folder(file.parent)), []).append(mine)
    refs: dict[str, list[Scores]] = {}
    for (name, data, _), runs_of in seeds.items():
        if name == reference:
            refs.setdefault(data, runs_of)
    several = len({str(r["dataset"]) for r in rows}) > 1  # then a comparison's name says its data set
    for (name, data, _), runs_of in seeds.items():
        on = f"{name} on {data or 'an unnamed data set'}" if several else name
        table.driving.append((name, *_driving(runs_of, on)))
        table.driving_data.append(data)
        if name != reference and data in refs:
            table.against.append((name, *_against(refs[data], runs_of, on)))
            table.against_data.append(data)
    return table


def model_folder(run: Path) -> Path:
    """The folder of the model a run is a seed of: the parent of a `seed<k>` run folder, else the run itself (runs
    in other folders are other models, even of one class)."""
    return run.parent if re.fullmatch(r"seed\d+", run.name) else run


def cell(c: Comparison) -> str:
    """A Table I difference and its interval, with Table I's 3 decimals: '-0.012 [-0.020, -0.004]'."""
    return c.cell(relative=False, decimals=3)


def _verdict_cell(c: Comparison | None) -> str:
    if c is None:
        return "n/a"
    return f"{cell(c)} {ONE_RUN if c.verdict == TOO_FEW and c.unit != 'seeds' else c.verdict}"


def markdown(table: Table1) -> str:
    """Table I's rows, then the reference against each model and each model's driving against traffic frames."""
    text = table1_markdown(table.rows)
    missing = [str(r["model"]) for r, s in zip(table.rows, table.scores, strict=True) if s is None]
    labels = [f"{label} {subset}" for subset in SUBSETS for _, label, _ in METRICS]
    keys = [f"{score}{'' if subset == 'all' else '_driving'}" for subset in SUBSETS for score, _, _ in METRICS]
    if table.against:
        head = ["Network", "frames", *(f"{label} (ref − it)" for label in labels), TEST_DATA]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for (name, cells, frames, paired), data in zip(table.against, table.against_data, strict=True):
            lines.append("| " + " | ".join([name, f"{frames}{'' if paired else ' (unpaired)'}",
                                            *(_verdict_cell(cells.get(k)) for k in keys), data or "n/a"]) + " |")
        text += (f"\n{table.reference} (ref) against each model tested on the same data set: the difference of "
                 "means and its 95% interval, then the verdict on \"ref's D_KL below, CC above it\"\n\n"
                 + "\n".join(lines) + "\n")
    if table.driving:
        head = ["Network", "driving frames", "traffic frames",
                *(f"{label} driving − traffic" for _, label, _ in METRICS), TEST_DATA]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for (name, cells, n_driving, n_traffic), data in zip(table.driving, table.driving_data, strict=True):
            lines.append("| " + " | ".join([name, str(n_driving), str(n_traffic),
                                            *(_verdict_cell(cells.get(score)) for score, _, _ in METRICS),
                                            data or "n/a"]) + " |")
        text += ("\nDriving against traffic frames: the difference of means and its 95% interval, then the verdict "
                 "on \"driving frames are easier: D_KL below, CC above the traffic frames'\"\n\n"
                 + "\n".join(lines) + "\n")
    if table.against or table.driving:
        text += ("\nIntervals: a model's runs are its seeds. With several seeds a side the interval is over seeds and "
                 "frames (the crossed design where both sides scored the same frames, else a t interval over the "
                 "seeds' means; driving against traffic pairs each seed's two means), and fewer than 3 seeds a side "
                 "is \"too few seeds\". With one run a side it is a percentile bootstrap over that run's test frames "
                 "(10,000 resamples), which holds the frames' noise only, not the training's, and consecutive frames "
                 "are not independent: such a verdict is withheld (\"one run\"). Two models are compared frame by "
                 "frame on the frames both scored (paired; the frames column), else (unpaired) each side's frames "
                 "apart; driving and traffic frames are different frames, taken apart.\n")
    if missing:
        text += ("\nNo test_scores.npz (tested before per-frame scores were kept), no intervals: "
                 f"{', '.join(missing)}.\n")
    return text


def table1(runs: list[str] | None = None, out: str = "reports/table1.md", reference: str = REFERENCE) -> str:
    """Collect the Table I rows of several `gazeattn test` runs (folders or table1_row.csv files) into `out` (.md and
    .csv), each row with its test data set, with the reference model against each other model on the same test
    data set and driving against traffic frames (95% intervals).

    Args:
        runs: run folders (each with its rows: table1_row.csv and one table1_row.<data set>.csv per other test
            data set; a folder without: the rows of the newest run below it) or row files, in table order.
        out: the Markdown file to write; the CSV goes beside it with the suffix .csv.
        reference: the model the others are compared with (Table I's `model` name).
    """
    ownership.folder_for(out, "gazeattn table1")
    if not runs:
        raise DataError("--runs", "give at least one run folder or table1_row.csv")
    table = build(runs, reference)
    text = write(table, Path(out))
    print(text, end="")
    return text


def write(table: Table1, out: Path) -> str:
    """Write Table I (`markdown`) as `out` and its rows' CSV beside it (atomically); returns the Markdown."""
    out = Path(out)
    text = markdown(table)
    with atomic_path(out) as tmp:
        tmp.write_text("Table I: gaze prediction on the test episodes\n\n" + text)
    write_table1_csv(out.with_suffix(".csv"), table.rows)
    return text
