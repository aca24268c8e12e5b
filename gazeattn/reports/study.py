"""`gazeattn study-report`: does human attention help the agents? The paper's claims across training-set sizes.

The study (`configs/study/pipeline.yaml`, `make study`) trains every agent at several training-set sizes (the
first N files of SeqTrain: `DrivingDataModule(train_files=N)`, so a smaller set is a subset of a larger one),
several seeds each, with the same steps at every size, and drives them at the largest size. This report reads
those runs and writes `<out>/report.md` with:
- each agent's test MAE against raw's (and dual's against dual_raw's) at each size, relative, with its 95%
  interval (Table II's comparisons: gazeattn.stats.compare, two-level over seeds and test frames), as a figure
  against the training frames (log x) and as a table, and the sentence saying at which size, if any, dual's gain
  appears;
- the verdict table of gazeattn.reports.report, the agents' claims once per size and over all sizes (the rule:
  the verdict every size gives where all agree, else undecided), Table I's once, each with its verdict under
  Holm's step-down over the table's claims (family-wise 5%);
- per size the learning speed (gazeattn.reports.learning), Table II (gazeattn.reports.table2, against an
  image-blind floor fit on the same training files) and Figure 7; Table III at the largest size; Table I;
- the CPU and the agents' trainer precision.
Nothing here computes a statistic: every interval and verdict comes from the tables' code and gazeattn.stats.
`--rows_out` also writes the rows the report read, and `--rows` writes the same tables and text again from them
alone, without the runs or the data (gazeattn.reports.rows).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.reports import figures, learning, table1
from gazeattn.reports.blind import BLIND_AGENTS
from gazeattn.reports.report import (
    ClaimEvidence,
    agent_claims,
    attribution_section,
    cpu_model,
    drive_section,
    gaze_claims,
    holm_rows,
    machine_section,
    verdict_markdown,
    write_report,
)
from gazeattn.reports.rows import Inputs, start_report, write_rows
from gazeattn.reports.table2 import (
    CONTROL,
    REFERENCE,
    Against,
    collect,
    comparisons,
    held_out_files,
    summarise,
    write_table,
)
from gazeattn.runs import ALL_TOWNS, read_curve
from gazeattn.stats import SUPPORTED, UNDECIDED, Comparison, agreement

__all__ = ["Size", "build_size", "gain_sentence", "versus_rows", "study_verdict_rows", "study_report"]

CONTROL_KEY = " vs ".join(CONTROL)  # "dual vs dual_raw": Table II's name of the capacity control
PAPER_DUAL = -0.255  # the paper's dual MAE against raw's (Table II), drawn on the figure
EVERY_SIZE = "all sizes (where they agree)"


@dataclass
class Size:
    """One training-set size: its files, the frames its runs trained on (Table II's train_frames; None where the
    rows do not say), Table II's rows and comparisons, the agents' summaries, their validation curves and
    learning speed, and the agents' claims at this size."""

    files: int
    frames: float | None
    rows: list[dict]
    versus: dict[str, dict[str, Against]]
    summary: dict[str, dict]
    curves: dict[str, list[list[tuple[int, float]]]]
    speed: learning.Learning
    claims: list[ClaimEvidence]
    curves_on: learning.CurveSplit | None = None  # the curves' split and its floor (None: not built from runs)

    @property
    def label(self) -> str:
        """'3,000 frames', or '15 files of SeqTrain' where the rows do not give the frames."""
        return f"{self.frames:,.0f} frames" if self.frames is not None else self.files_words

    @property
    def files_words(self) -> str:
        """'15 files of SeqTrain' ('1 file')."""
        return f"{self.files} file{'' if self.files == 1 else 's'} of SeqTrain"

    @property
    def slug(self) -> str:
        """The size in file names: 'files15'."""
        return f"files{self.files}"


def _trained(rows: Sequence[dict], what: str) -> list[str]:
    """The distinct values of a column of the agents' whole-split rows (train_frames, step), NaN left out."""
    values = set()
    for r in rows:
        if r.get("town", ALL_TOWNS) != ALL_TOWNS or str(r["agent"]) in BLIND_AGENTS:
            continue
        value = r.get(what)
        if isinstance(value, float) and math.isnan(value):
            continue
        if value not in (None, ""):
            number = float(value)
            values.add(str(int(number)) if number.is_integer() else str(number))
    return sorted(values, key=float)


def build_size(files: int, agents: Sequence[str], seeds: Sequence[int], inputs: Inputs, agent_run: str,
               speed_factor: float = 25.0) -> Size:
    """Table II's rows and comparisons, the curves, the learning speed and the agents' claims of one size (the runs
    `agent_run` names with train_files=files, under `inputs.logs`); the image-blind floor fit on the same first
    `files` files (from the data, or as the rows hold it)."""
    logs = inputs.logs
    runs = {a: [logs / agent_run.format(train_files=files, agent=a, seed=s) for s in seeds] for a in agents}
    rows = collect([r for a in agents for r in runs[a]])
    hold_out = held_out_files(rows)
    rows += inputs.blind_rows(files, hold_out, speed_factor)
    frames = _trained(rows, "train_frames")
    if len(frames) > 1:
        raise DataError(logs / agent_run.format(train_files=files, agent="*", seed="*"),
                        f"the runs of train_files {files} trained on different frame counts: {', '.join(frames)}")
    versus = comparisons(rows)
    summary = {str(e["agent"]): e for e in summarise(rows)}
    curves = {a: [read_curve(run, "mae") for run in runs[a]] for a in agents}
    blind = summary[BLIND_AGENTS[0]]
    on = inputs.curves(files, hold_out, {m: float(blind[f"{m}_mean"]) for m in ("mse", "mae")}, speed_factor)
    speed = learning.build(curves, float(on.floor["mae"]), curves_on=on.split)
    return Size(files, float(frames[0]) if frames else None, rows, versus, summary, curves, speed,
                agent_claims(versus, speed), on)


def _comparison(size: Size, key: str) -> Comparison | None:
    pair = size.versus.get(key)
    return pair["mae"].comparison if pair else None


def _names(labels: Sequence[str]) -> str:
    return labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]


def gain_sentence(sizes: Sequence[Size], key: str = "dual", reference: str = REFERENCE) -> str:
    """At which training-set sizes, if any, dual's test MAE is below `reference`'s (`key`: Table II's comparison,
    "dual" against raw or "dual vs dual_raw"): the sizes whose verdict on "below" is supported, in one sentence
    with every size's interval."""
    measured = [(s, c) for s in sizes if (c := _comparison(s, key)) is not None]
    if not measured:
        return f"Dual against {reference}: not measured at any size (no size has runs of both to compare)."
    detail = "; ".join(f"{s.label}: {c.cell()}, {c.verdict}" for s, c in measured)
    won = [s for s, c in measured if c.verdict == SUPPORTED]
    if not won:
        return (f"At no training-set size studied is dual's test MAE clearly below {reference}'s (relative "
                f"difference and 95% interval per size: {detail}).")
    files = [s.files for s in won]
    if files == [s.files for s in sizes]:
        where = f"at every size studied ({sizes[0].label} to {sizes[-1].label})"
    elif files == [sizes[-1].files]:
        where = f"at the largest size only, {won[0].label}"
    elif files == [s.files for s in sizes if s.files >= files[0]]:
        where = f"from {won[0].label} on ({_names([s.label for s in won])})"
    else:
        where = f"at {_names([s.label for s in won])} only"
    return (f"Dual's gain over {reference} appears {where}: there its test MAE's 95% interval lies wholly below "
            f"{reference}'s (per size: {detail}).")


def paper_size_sentence(sizes: Sequence[Size], paper: float = PAPER_DUAL) -> str:
    """Whether a gain as large as the paper's (dual's MAE `paper` relative to raw's) is still possible at each size:
    ruled out where the 95% interval of dual against raw lies wholly above it, else within reach."""
    measured = [(s, c) for s in sizes if (c := _comparison(s, "dual")) is not None]
    if not measured:
        return "The paper's effect size: not measured at any size."
    out = [s.label for s, c in measured if c.rel_low > paper]
    kept = [s.label for s, c in measured if c.rel_low <= paper]
    words = f"{paper * 100:+.1f}%"
    if not kept:
        return (f"A gain as large as the paper's ({words} MAE) is ruled out at every size measured: each interval of "
                f"dual against raw lies wholly above it ({_names(out)}).")
    if not out:
        return f"A gain as large as the paper's ({words} MAE) stays inside the interval at every size measured."
    return (f"A gain as large as the paper's ({words} MAE) is ruled out at {_names(out)} (the interval lies wholly "
            f"above it) and stays inside the interval at {_names(kept)}.")


def versus_rows(sizes: Sequence[Size], agents: Sequence[str]) -> list[tuple[str, list[Against | None]]]:
    """Each agent against raw, then dual against dual_raw: [(comparison name, its MAE Against per size)]."""
    keys = [a for a in agents if a != REFERENCE] + ([CONTROL_KEY] if set(CONTROL) <= set(agents) else [])
    return [(k, [s.versus.get(k, {}).get("mae") for s in sizes]) for k in keys]


def _versus_cell(against: Against | None) -> str:
    if against is None:
        return "n/a (no runs)"
    if against.comparison is None:
        return against.cell()
    return f"{against.cell()}, {against.verdict()}"


def versus_markdown(sizes: Sequence[Size], agents: Sequence[str]) -> str:
    """The figure's numbers as a table: per comparison and size the MAE's relative difference, its 95% interval,
    the claim and its verdict (Table II's cells)."""
    head = ["MAE against", *(s.label for s in sizes)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, cells in versus_rows(sizes, agents):
        name = key if key == CONTROL_KEY else f"{key} vs {REFERENCE}"
        lines.append("| " + " | ".join([name, *(_versus_cell(a) for a in cells)]) + " |")
    return "\n".join(lines) + "\n"


def _write_versus_csv(sizes: Sequence[Size], agents: Sequence[str], path: Path) -> None:
    fields = ["comparison", "train_files", "train_frames", "mae_rel", "mae_rel_low", "mae_rel_high", "poi", "claim",
              "verdict", "interval_level", "seeds_a", "seeds_b", "paired_seeds", "p_supported", "p_contradicted"]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for key, cells in versus_rows(sizes, agents):
            for size, against in zip(sizes, cells, strict=True):
                c = against.comparison if against is not None else None
                if c is None:
                    continue
                writer.writerow({"comparison": key, "train_files": size.files, "train_frames": size.frames or "",
                                 "mae_rel": c.rel_diff, "mae_rel_low": c.rel_low, "mae_rel_high": c.rel_high,
                                 "poi": c.prob_improvement, "claim": c.claim, "verdict": c.verdict,
                                 "interval_level": c.level, "seeds_a": c.n_a, "seeds_b": c.n_b,
                                 "paired_seeds": c.paired_seeds, "p_supported": c.p_supported,
                                 "p_contradicted": c.p_contradicted})


def _figure(sizes: Sequence[Size], agents: Sequence[str], path: Path) -> Path:
    by_frames = all(s.frames is not None for s in sizes)
    series = {}
    for key, cells in versus_rows(sizes, agents):
        points = [(s.frames if by_frames else s.files, c.rel_diff, c.rel_low, c.rel_high)
                  for s, a in zip(sizes, cells, strict=True) if a is not None and (c := a.comparison) is not None]
        series[key if key == CONTROL_KEY else f"{key} vs {REFERENCE}"] = points
    return figures.figure_versus_size(
        series, path, xlabel="training frames" if by_frames else "training files (SeqTrain's first N)",
        ylabel="test MAE difference (agent − reference) / reference (%)",
        title="Each agent against raw by training-set size (95% intervals)",
        levels={"paper: dual vs raw, -25.5%": PAPER_DUAL}, dashed=[CONTROL_KEY])


def _held(note: str) -> str:
    """The verdict of a Holm column's cell ('undecided at this size (p 0.013, Holm 0.065, family of 17)')."""
    return note.split(" (p ")[0]


def study_verdict_rows(gaze: table1.Table1, sizes: Sequence[Size]) -> list[list[str]]:
    """The verdict table: Table I's claims once, then each agent claim at every size and over all sizes (the verdict
    every size gives where they agree, else undecided: `agreement`); the last column each verdict under Holm's
    step-down over every measured claim of the table (Table I's and each claim at each size: the family)."""
    labelled = [(c.claim, c) for c in gaze_claims(gaze)]
    first = sizes[0].claims if sizes else []
    for k, claim in enumerate(first):
        labelled += [(f"{claim.claim} — {s.label}", s.claims[k]) for s in sizes]
    held = holm_rows(labelled)
    gaze_rows = len(labelled) - len(first) * len(sizes)
    rows = held[:gaze_rows]
    for k, claim in enumerate(first):
        mine = held[gaze_rows + k * len(sizes):gaze_rows + (k + 1) * len(sizes)]
        rows += mine
        verdicts, kept = [r[1] for r in mine], [_held(r[4]) for r in mine]
        evidence = "Per size: " + "; ".join(f"{s.label} {v}" for s, v in zip(sizes, verdicts, strict=True)) + "."
        overall, overall_kept = agreement(verdicts), agreement(kept)
        decide = "—" if overall != UNDECIDED or len(set(verdicts)) == 1 else "the sizes disagree: see each size's row"
        rows.append([f"{claim.claim} — {EVERY_SIZE}", overall, evidence, decide, overall_kept])
    return rows


def glance_markdown(rows: Sequence[Sequence[str]], sizes: Sequence[Size]) -> str:
    """The verdict table's verdicts alone, one row per claim, one column per size and one over all sizes; a verdict
    Holm's adjustment over the table's claims does not keep is followed by what it keeps ('supported; Holm:
    undecided at this size')."""
    def cell(r: Sequence[str]) -> str:
        kept = _held(r[4])
        return r[1] if kept == r[1] else f"{r[1]}; Holm: {kept}"

    verdicts = {r[0]: cell(r) for r in rows}
    head = ["Claim", *(s.label for s in sizes), EVERY_SIZE]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    claims = [r[0] for r in rows if " — " not in r[0]]  # Table I's: one gaze model for every size
    lines += ["| " + " | ".join([c, *("—" for _ in sizes), verdicts[c]]) + " |" for c in claims]
    for claim in dict.fromkeys(r[0].split(" — ")[0] for r in rows if " — " in r[0]):
        cells = [verdicts.get(f"{claim} — {s.label}", "—") for s in sizes] + [verdicts[f"{claim} — {EVERY_SIZE}"]]
        lines.append("| " + " | ".join([claim, *cells]) + " |")
    return "\n".join(lines) + "\n"


# the command's defaults: configs/study/report.yaml's
GAZE_RUNS = ("gaze/mean_map", "gaze/deepgaze", "gaze/mlnet", "gaze/rmdn", "gaze/rgb_branch", "gaze/flow_branch",
             "gaze/fusion", "gaze/intention")
AGENTS = ("raw", "baseline", "hard", "soft", "dual", "dual_raw")


def _sizes_words(sizes: Sequence[Size]) -> str:
    """The training-set sizes in words: "3 training-set sizes (a, b, c: the first files of SeqTrain, each set inside
    the next)", or "one training-set size (a: the first files of SeqTrain)"."""
    labels = ", ".join(s.label for s in sizes)
    if len(sizes) == 1:
        return f"one training-set size ({labels}: the first files of SeqTrain)"
    return f"{len(sizes)} training-set sizes ({labels}: the first files of SeqTrain, each set inside the next)"


def _steps_sentence(sizes: Sequence[Size]) -> str:
    """How many steps the runs trained: the same at every size (a fixed compute budget per run), or which."""
    steps = _trained([r for s in sizes for r in s.rows], "step")
    if len(steps) == 1:
        return (f"Every run trained {steps[0]} steps, the same at every size: a fixed compute budget per run, so a "
                "larger set buys more different frames, not more training.")
    return f"The runs trained {', '.join(steps) or 'an unrecorded number of'} steps (see each size's heading)."


def study_report(
    gaze_runs: Sequence[str] = GAZE_RUNS,
    agents: Sequence[str] = AGENTS,
    seeds: Sequence[int] = (1, 2, 3, 4, 5),
    sizes: Sequence[int] = (15, 60, 240),
    logs: Path = Path("lightning_logs/study"),
    out: Path = Path("reports/study"),
    agent_run: str = "agents/files{train_files}/{agent}/seed{seed}",
    cil_root: Path = Path("data/study/corl2017"),
    speed_factor: float = 25.0,
    drive_run: str | None = "drive",
    attribution: str | None = None,
    notes: str = "",
    rows: Path | None = None,
    rows_out: Path | None = None,
) -> Path:
    """Write `<out>/report.md`: does human attention help the agents, across training-set sizes (module docstring).

    Args:
        gaze_runs: gaze run folders under `logs`, in Table I order.
        agents: agent names (raw, hard, soft, baseline, dual, dual_raw).
        seeds: the seeds of each agent at each size.
        sizes: the training-set sizes, as the training split's first N files (`train_files`), smallest first.
        (The defaults of these four are configs/study's; as options, a test can shrink them.)
        logs: the study's run folder.
        out: the report folder.
        agent_run: an agent run's folder under `logs`, with {train_files}, {agent} and {seed}.
        cil_root: the CoRL2017 folder the agents trained on (the image-blind floor of each size).
        speed_factor: the agents' speed scaling (for the image-blind rows of Table II).
        drive_run: the `gazeattn drive` folder under `logs` whose episodes (the agents of the largest size) make
            Table III; none: no Table III.
        attribution: the folder (under `out`, or absolute) where `gazeattn attribution` wrote where the agents
            (of the largest size) look; none: no such section.
        notes: free text appended to the report.
        rows: a folder of shipped rows (`rows_out` of an earlier report) to read in place of `logs` and
            `cil_root` (gazeattn.reports.rows): the same tables and text, byte for byte, without runs or data.
        rows_out: also write the rows this report reads into this folder (the runs' rows, test frames, curves,
            precision and held-out files, the drive's episodes, the image-blind floors, the attribution table).
    """
    what = "gazeattn study-report"
    args = {"gaze_runs": gaze_runs, "agents": agents, "seeds": seeds, "sizes": sizes, "agent_run": agent_run,
            "speed_factor": speed_factor, "drive_run": drive_run, "attribution": attribution, "notes": notes}
    inputs, rows_out = start_report(out, logs, cil_root, rows, rows_out, what, args)
    logs, out = inputs.logs, Path(out)
    if not sizes or sorted(sizes) != list(sizes) or len(set(sizes)) != len(sizes):
        raise DataError("sizes", f"expected training-set sizes (train files) smallest first, got {sizes}")
    out.mkdir(parents=True, exist_ok=True)
    gaze = table1.build([logs / r for r in gaze_runs])
    table1_md = table1.write(gaze, out / "table1.md")
    built = [build_size(n, agents, seeds, inputs, agent_run, speed_factor) for n in sizes]
    largest = built[-1]

    _figure(built, agents, out / "fig_versus_size.png")
    _write_versus_csv(built, agents, out / "versus_size.csv")
    per_size = []
    for size in built:
        on = size.curves_on
        figures.figure_curves(size.curves, out / f"fig7_{size.slug}.png", ylabel=f"{on.words} task-weighted MAE",
                              title=f"{on.words.capitalize()} MAE during training, {size.label} (mean over seeds; "
                                    "band: min to max)",
                              levels={"image-blind (per-command mean)": float(on.floor["mae"])})
        steps = _trained(size.rows, "step")
        table2_md = write_table(size.rows, out / f"table2_{size.slug}.md", size.versus)
        per_size += [
            f"### {size.label} ({size.files_words}; trained steps: {', '.join(steps) or 'not recorded'})",
            "", "Learning speed:", "", learning.markdown(size.speed), "", "Table II:", "", table2_md, "",
            f"![Figure 7 at {size.label}](fig7_{size.slug}.png)", "",
        ]

    rows = study_verdict_rows(gaze, built)
    runs = [(f"{a} ({s.label})", str(k), logs / agent_run.format(train_files=s.files, agent=a, seed=k))
            for s in built for a in agents for k in seeds]
    cpu = inputs.cpu(cpu_model())
    drive = inputs.drive(drive_run, out) if drive_run else None
    attribution_at = out / attribution if attribution else None
    which = (f"At the largest training-set size only ({largest.label}): every seed of every agent there, "
             "the expert and the image-blind agent.")
    text = [
        "# Does human attention help the agents? The study across training-set sizes", "",
        f"Agents {', '.join(agents)}, {len(seeds)} seeds each, at {_sizes_words(built)}, on the data the pipeline "
        f"was given (the synthetic world). {_steps_sentence(built)} Every run is tested on the whole test split.", "",
        "## The answer", "",
        f"- {gain_sentence(built, 'dual', REFERENCE)}",
        f"- {paper_size_sentence(built)}",
        f"- {gain_sentence(built, CONTROL_KEY, CONTROL[1])}", "",
        "Verdicts at a glance (Table I's claims are about the gaze models, trained once for every size):", "",
        glance_markdown(rows, built), "",
        "## The paper's claims: verdicts", "",
        "Each verdict is read off a 95% interval (gazeattn.stats; the rules: supported when the whole interval lies "
        "on the claim's side, contradicted when it lies wholly on the other, else undecided at this size), never off "
        f"a point estimate. \"{EVERY_SIZE}\": the verdict every size gives where all agree, else undecided (one "
        "size alone neither supports nor contradicts a claim over sizes). Intervals are t intervals over seeds "
        "(docs/statistics.md), below 3 seeds a side \"too few seeds\". Each verdict holds its own 5% error; the "
        "last column (and \"Holm:\" at a glance) holds 5% over the whole table: Holm's step-down on the p-values "
        "of every measured claim in it, Table I's and each claim at each size. The intervals are in the tables "
        "below.", "",
        verdict_markdown(rows), "",
        *machine_section(runs, cpu), "",
        "## Each agent against raw, by training-set size", "",
        "The relative difference of the mean test MAE over seeds, (agent − raw) / raw (dual against dual_raw: "
        "(dual − dual_raw) / dual_raw), with its 95% interval (two-level bootstrap: seeds, then each seed's test "
        "frames), and the verdict on the paper's claim for the agent (Table II's).", "",
        "![MAE difference to raw against training frames](fig_versus_size.png)", "",
        versus_markdown(built, agents), "",
        "## Learning speed and Table II, by training-set size", "",
        *per_size,
        *(drive_section(drive, out, largest.summary, which) if drive else []),
        *(attribution_section(attribution_at, out, inputs.attribution(attribution_at)) if attribution_at else []),
        "## Table I: gaze prediction", "", table1_md, "",
    ]
    path = write_report(out, text, notes, "study report")
    if rows_out is not None:
        write_rows(rows_out, inputs, what, args, [run for _, _, run in runs], [logs / r for r in gaze_runs], cpu,
                   drive, attribution_at)
    return path

