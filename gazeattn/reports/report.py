"""`gazeattn report`: the verdict on each of the paper's claims, Table I, Table II, the learning speed, Figures 4, 5
and 7 and (given a drive) Table III from the runs of a pipeline, in one Markdown file.

Every verdict comes from an interval of gazeattn.stats (the tables' comparisons), never from a point estimate:
"supported", "contradicted", "undecided at this size" or "too few seeds", with `seeds_to_decide`'s sentence
for the undecided; a claim the runs cannot speak to (no dual_raw runs, say) is "not measured here". The verdict
table also gives each claim's verdict with the family-wise error over the table's claims held at 5% (Holm's
step-down on the claims' p-values, which invert the same intervals: `holm_rows`). A margin claim carries its
margin in its name ("within ±10% of raw (equivalence)"). The report also states the CPU
it was written on and each agent run's trainer precision: other hardware or precision gives other digits.
gazeattn.reports.study builds the study's report (several training-set sizes) from the same pieces: the claims'
comparisons (`gaze_claims`, `agent_claims`), the verdict table, the machine and the closed-loop sections. Both
write the rows they read with `--rows_out` and write themselves again from rows with `--rows`
(gazeattn.reports.rows)."""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import h5py
import numpy as np

from gazeattn.data.sidecars import read_mean_map as read_sidecar_mean_map
from gazeattn.data.sidecars import read_sidecar_row
from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.reports import figures, learning, table1, table3
from gazeattn.reports.blind import BLIND_AGENTS
from gazeattn.reports.rows import Drive, DriveNames, start_report, write_rows
from gazeattn.reports.table2 import (
    CONTROL,
    Against,
    blind_fraction,
    collect,
    comparisons,
    held_out_files,
    seed_values,
    summarise,
    towns_of,
    write_table,
)
from gazeattn.runs import EXAMPLES, read_curve, run_precision
from gazeattn.stats import (
    CONTRADICTED,
    MIN_SEEDS,
    SUPPORTED,
    TOO_FEW,
    UNDECIDED,
    Comparison,
    adjusted_verdict,
    claim_words,
    combine,
    combined_pvalues,
    group_mean_interval,
    holm,
    verdict,
)
from gazeattn.stats.tinterval import mean_pivot


def _mask_example(cil_root: Path, split: str, frame: int, attention_root: Path | None = None,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image (88, 200, 3) uint8, attention (88, 200), mean map (88, 200)) of one driving frame."""
    files = sorted((cil_root / split).glob("data_*.h5"))
    if not files:
        raise DataError(cil_root / split, "no data_*.h5 files")
    for source in files:  # the frame-th row of the split, counting across its files
        with h5py.File(source, "r") as f:
            rows = len(f["rgb"])
            if frame < rows:
                image = f["rgb"][frame]
                break
        frame -= rows
    else:
        raise DataError(cil_root / split, "mask_frame: the split has fewer frames than asked")
    attention_root = cil_root / "attention" if attention_root is None else attention_root
    attention = read_sidecar_row(attention_root, split, source, frame).astype(np.float32)
    return image, attention, read_sidecar_mean_map(attention_root)


def _examples(run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    path = run / EXAMPLES
    if not path.is_file():
        raise DataError(path, "missing: run `gazeattn test` on this gaze model first")
    with h5py.File(path, "r") as f:
        return f["frames"][()], f["predicted"][()], f["ground_truth"][()]


CLEAR_WIN = 0.5  # an agent whose MAE is at most this fraction of the blind predictor's has learned from the frames
NOT_MEASURED = "not measured here"
DUAL_CLAIM = "dual below raw (paper: -25.5% MAE)"
CONTROL_CLAIM = "dual's gain survives dual_raw"
HARD_CLAIM = f"hard {claim_words('close', 'raw')}"  # hard within ±10% of raw (equivalence)
SOFT_CLAIM = f"soft: {claim_words('no_gain', 'raw')}"  # soft: no gain larger than 10% over raw (non-superiority)


def _weakest(parts: Sequence[Comparison]) -> Comparison:
    """The part that decides a combined verdict: a contradicted one, else the undecided one needing most seeds."""
    against = [c for c in parts if c.verdict == "contradicted"]
    if against:
        return against[0]
    open_ = [c for c in parts if c.verdict in (UNDECIDED, TOO_FEW)]
    if open_:
        return max(open_, key=lambda c: math.inf if c.seeds_needed() is None else c.seeds_needed())
    return parts[0]


def _claim(claim: str, parts: Sequence[Comparison], evidence: str,
           cell: Callable[[Comparison], str] = Comparison.cell, unmeasured: str = "") -> list[str]:
    """One row of the verdict table from the comparisons the claim is made of (`combine`d); `unmeasured`: the
    parts that could not be compared (then all the others supported leave the claim undecided)."""
    if not parts:
        return [claim, NOT_MEASURED, evidence, "—"]
    outcome = combine(c.verdict for c in parts)
    weakest = _weakest(parts)
    if len(parts) > 1:
        counts = {v: sum(c.verdict == v for c in parts) for v in ("supported", "contradicted", UNDECIDED, TOO_FEW)}
        evidence += (f" {len(parts)} comparisons: {counts['supported']} supported, {counts['contradicted']} "
                     f"contradicted, {counts[UNDECIDED]} undecided" + (f", {counts[TOO_FEW]} with too few seeds"
                                                                         if counts[TOO_FEW] else ""))
        if outcome != "supported":
            evidence += f"; deciding: {weakest.name} {cell(weakest)} ({weakest.verdict})"
        evidence += "."
    decide = weakest.to_decide() if outcome in (UNDECIDED, TOO_FEW) else "—"
    if unmeasured and outcome == "supported":
        outcome, decide = UNDECIDED, f"the comparisons not made: {unmeasured}"
    return [claim, outcome, evidence.strip(), decide]


@dataclass(frozen=True)
class ClaimEvidence:
    """One claim of the paper as the runs speak to it: the comparisons it is made of (none: not measured here,
    `evidence` says why), the evidence in words, how a comparison prints in it, and what could not be compared."""

    claim: str
    parts: tuple[Comparison, ...]
    evidence: str
    cell: Callable[[Comparison], str] = Comparison.cell
    unmeasured: str = ""

    def row(self, claim: str | None = None) -> list[str]:
        """The verdict table's row [claim, verdict, evidence, what would decide it] (`claim`: another label)."""
        return _claim(claim or self.claim, self.parts, self.evidence, self.cell, self.unmeasured)

    def p_value(self) -> float:
        """The p-value of the claim's verdict (supported: the parts' intersection-union p; contradicted: the least
        part's, Bonferroni over the parts; undecided: the smaller); NaN where nothing was measured."""
        if not self.parts:
            return math.nan
        clean = [(1.0 if math.isnan(c.p_supported) else c.p_supported,
                  1.0 if math.isnan(c.p_contradicted) else c.p_contradicted) for c in self.parts]
        p_sup, p_con = combined_pvalues(clean)
        if self.unmeasured:
            p_sup = 1.0  # a claim with parts not compared cannot be supported
        outcome = self.row()[1]
        return p_sup if outcome == SUPPORTED else p_con if outcome == CONTRADICTED else min(p_sup, p_con)


def _p(value: float) -> str:
    return "< 0.0001" if value < 1e-4 else f"{value:.2g}"


def holm_rows(labelled: Sequence[tuple[str, ClaimEvidence]]) -> list[list[str]]:
    """The verdict table's rows [claim, verdict, evidence, what would decide it, verdict under Holm] of the claims
    (each with its label), the family every measured claim of them: Holm's step-down at 5% on their p-values."""
    rows = [evidence.row(label) for label, evidence in labelled]
    p = [evidence.p_value() for _, evidence in labelled]
    tested = [i for i, v in enumerate(p) if not math.isnan(v)]
    adjusted = dict(zip(tested, holm(p[i] for i in tested), strict=True))
    out = []
    for i, row in enumerate(rows):
        if i in adjusted:
            held = adjusted_verdict(row[1], adjusted[i])
            note = f"{held} (p {_p(p[i])}, Holm {_p(adjusted[i])}, family of {len(tested)})"
        else:
            note = row[1]
        out.append([*row, note])
    return out


def gaze_claims(gaze: table1.Table1) -> list[ClaimEvidence]:
    """Table I's claims: IB best (below on D_KL, above on CC, than every other model), driving frames easier.
    Where Table I holds several test data sets, each claim pools every data set's comparisons, and a row per
    data set follows it ("... on <data set>"): a model best on one data set need not be on another."""
    datasets = list(dict.fromkeys([*gaze.against_data, *gaze.driving_data]))
    pooled = _gaze_claims(gaze, None)
    if len(datasets) < 2:
        return pooled
    per = [_gaze_claims(gaze, data) for data in datasets]
    return [row for k, claim in enumerate(pooled)
            for row in (claim, *(replace(rows[k], claim=f"{claim.claim} on {data or 'an unnamed data set'}")
                                 for data, rows in zip(datasets, per, strict=True)))]


def _gaze_claims(gaze: table1.Table1, dataset: str | None) -> list[ClaimEvidence]:
    """Table I's two claims from the comparisons on one test data set (None: on every one)."""
    def mine(data: str) -> bool:
        return dataset is None or data == dataset

    several = len({*gaze.against_data, *gaze.driving_data}) > 1  # then the evidence names each data set

    def named(name: str, data: str) -> str:
        return f"{name} on {data or 'an unnamed data set'}" if several else name

    against = [(a, data) for a, data in zip(gaze.against, gaze.against_data, strict=True) if mine(data)]
    parts = [c for (_, cells, _, _), _ in against for c in cells.values()]
    models = ", ".join(named(name, data) for (name, *_), data in against)
    unscored = [str(r["model"]) for r, s in zip(gaze.rows, gaze.scores, strict=True)
                if s is None and mine(str(r["dataset"]))]
    best = ClaimEvidence(
        "IB best in Table I", tuple(parts),
        f"{gaze.reference} against {models}: D_KL below and CC above on all and on driving frames "
        "(intervals over test frames, one run per model)." if parts else
        f"no {gaze.reference} run with test_scores.npz and another model to compare", table1.cell,
        unmeasured=f"{', '.join(unscored)} (no test_scores.npz)" if unscored else "")
    ib = [(named(name, data), cells) for (name, cells, _, _), data in
          zip(gaze.driving, gaze.driving_data, strict=True) if name == gaze.reference and mine(data)]
    ib_parts = [c for _, cells in ib for c in cells.values()]
    easier = ClaimEvidence(
        "driving frames easier than traffic frames", tuple(ib_parts),
        "; ".join(f"{name}: " + "; ".join(f"{k.upper()} driving − traffic {table1.cell(c)}" for k, c in cells.items())
                  for name, cells in ib if cells)
        + "." if ib_parts else f"no {gaze.reference} run with both driving and traffic test frames", table1.cell)
    return [best, easier]


def agent_claims(versus: Mapping[str, Mapping[str, Against]], speed: learning.Learning) -> list[ClaimEvidence]:
    """The agents' claims from one set of runs (Table II's comparisons, the learning speed): dual below raw,
    dual learns faster, hard within ±10% of raw, soft no gain larger than 10%, dual's gain survives dual_raw."""
    def offline(key: str, claim: str, paper: str) -> ClaimEvidence:
        pair = versus.get(key)
        if not pair or pair["mae"].comparison is None:
            why = pair["mae"].reason if pair else "no such runs"
            return ClaimEvidence(claim, (), f"{why} ({paper})")
        mae, mse = pair["mae"], pair["mse"]
        c = mae.comparison
        return ClaimEvidence(claim, (c,), f"MAE {mae.cell()}, P(lower) {c.prob_improvement:.2f}; MSE {mse.cell()}; "
                                          f"claim: {mae.claim_words} ({paper}).")

    judged, unmade = speed.parts(), speed.unmade()
    faster = ClaimEvidence(
        "dual learns faster", tuple(judged),
        "area under the MAE curve and steps to raw's final MAE, dual against every other agent "
        "(intervals over seeds)." if judged else "fewer than 2 seeds' validation curves of dual or of the other agents",
        unmeasured=f"against {', '.join(unmade)} (fewer than 2 seeds' curves)" if unmade else "")
    return [offline("dual", DUAL_CLAIM, "paper: MAE -25.5%, MSE -12.6%"), faster,
            offline("hard", HARD_CLAIM, "paper: 0.0168 vs 0.0153"),
            offline("soft", SOFT_CLAIM, "paper: 0.0162 vs 0.0153"),
            offline(" vs ".join(CONTROL), CONTROL_CLAIM, "the same net with raw frames on both stacks; not in the paper")]


def verdict_rows(gaze: table1.Table1, versus: Mapping[str, Mapping[str, Against]],
                 speed: learning.Learning) -> list[list[str]]:
    """The verdict table: per claim of the paper [claim, verdict, evidence (the intervals), what would decide it,
    the verdict under Holm over the table's claims]."""
    return holm_rows([(c.claim, c) for c in (*gaze_claims(gaze), *agent_claims(versus, speed))])


def verdict_markdown(rows: Sequence[Sequence[str]]) -> str:
    """The verdict table as Markdown."""
    head = ["Claim", "Verdict", "Evidence (95% intervals)", "What would decide it",
            "Verdict, family-wise 5% (Holm)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def findings(agents: dict[str, dict], rows: Sequence[Mapping] = (),
             towns: dict[str, dict[str, dict]] | None = None) -> list[str]:
    """What else was measured: each agent against the image-blind floor (its MAE's interval against CLEAR_WIN
    times the floor), and the MAE per test town; `rows`: Table II's rows (their test frames), `towns`: the
    agents' summaries per test town."""
    lines = []
    blind = agents.get(BLIND_AGENTS[0])
    if blind:
        level = CLEAR_WIN * float(blind["mae_mean"])
        for name, a in agents.items():
            if name in BLIND_AGENTS:
                continue
            fraction = blind_fraction(a, blind)
            line = (f"{name}: test MAE {a['mae_mean']:.4f}, {fraction:.2f}x the image-blind predictor's "
                    f"({blind['mae_mean']:.4f}: the per-command mean of the training targets)")
            values = seed_values(rows, name)  # each seed's test frames, else its row's MAE
            if len(values) >= 2:  # the t interval of the seeds' means, as the comparisons' (docs/statistics.md)
                low, high = mean_pivot([float(np.mean(v)) for v in values]).interval()
                clear = verdict((low - level, high - level), "below") if len(values) >= MIN_SEEDS else TOO_FEW
                line += (f"; 95% interval [{low:.4f}, {high:.4f}]: below {CLEAR_WIN:g}x the floor "
                         f"({level:.4f}), {clear}")
            elif len(values) == 1 and isinstance(values, list):
                e = group_mean_interval(values)  # one seed: its frames alone, no verdict
                line += (f"; 95% interval over its test frames alone [{e.low:.4f}, {e.high:.4f}]: below "
                         f"{CLEAR_WIN:g}x the floor ({level:.4f}), {TOO_FEW}")
            lines.append(line + ".")
        lines.append(f"An agent not clearly below {CLEAR_WIN:g}x the floor learned little from the frames; a "
                     "comparison between such agents measures noise, not attention.")
    for town, per in (towns or {}).items():
        cells = ", ".join(f"{name} {e['mae_mean']:.4f}" for name, e in per.items())
        lines.append(f"Test MAE in {town} alone: {cells}.")
    return lines


def drive_findings(lines: Sequence[Mapping], table: Sequence[Mapping], offline: Mapping[str, Mapping]) -> list[str]:
    """What the closed loop shows, in plain words: the bounds, each agent against raw, and whether the offline
    ranking (Table II's MAE) predicts the driving one (success rate)."""
    rows = {str(e["agent"]): e for e in table}
    out = []
    for name, e in rows.items():
        mine = [r for r in lines if r["agent"] == name]
        turns, done = sum(int(r.get("turns", 0)) for r in mine), sum(int(r.get("turns_completed", 0)) for r in mine)
        turned = f"; turns completed {done} of {turns}" if turns else ""
        out.append(f"{name} drives: success {e['success_rate_mean']:.0f}% ± {e['success_rate_std']:.0f} over "
                   f"{e['seeds']} seed(s), {e['episodes']} episodes; route completion {e['route_completion_mean']:.0f}%; "
                   f"driving score {e['driving_score_mean']:.2f}{turned}.")
    expert, blind = rows.get("expert"), rows.get("blind")
    if expert and blind:
        out.append(f"The bounds: the expert succeeds in {expert['success_rate_mean']:.0f}% of its episodes, the "
                   f"image-blind agent in {blind['success_rate_mean']:.0f}%; an agent is only as good as where it "
                   "falls between them.")
    trained = [n for n in rows if n not in table3.BOUNDS]
    raw = rows.get("raw")
    if raw:
        for name, versus in table3.comparisons(lines).items():
            success, score = versus["success_rate"], versus["driving_score"]
            if isinstance(success, str) or isinstance(score, str):
                out.append(f"{name} vs raw in closed loop: success {rows[name]['success_rate_mean']:.0f}% vs "
                           f"{raw['success_rate_mean']:.0f}% ({success if isinstance(success, str) else score}).")
                continue
            out.append(f"{name} vs raw in closed loop: success {success.mean_a:.0f}% vs {success.mean_b:.0f}% "
                       f"({success.cell(relative=False, decimals=0)} points), better than raw: {success.verdict}; "
                       f"driving score {score.cell(relative=False, decimals=2)}, better than raw: {score.verdict}.")
    both = [n for n in trained if n in offline]
    if len(both) > 1:
        by_mae = sorted(both, key=lambda n: float(offline[n]["mae_mean"]))
        by_driving = sorted(both, key=lambda n: (-float(rows[n]["success_rate_mean"]),
                                                 -float(rows[n]["driving_score_mean"])))
        agree = by_mae[0] == by_driving[0]
        out.append(f"Offline order (test MAE, best first): {', '.join(by_mae)}; closed-loop order (success, then "
                   f"driving score): {', '.join(by_driving)}. These are orders of the means, not verdicts (the "
                   f"intervals above say which differences are more than chance): by the means the offline best is "
                   f"{'also' if agree else 'not'} the best driver"
                   f"{'' if agree else ' (offline error is a weak predictor of driving, Codevilla et al. 2018)'}.")
        if all(float(rows[n]["success_rate_mean"]) == 0 for n in both):
            out.append("No trained agent reaches a goal: the closed loop ranks them by route completion and "
                       "infractions alone, and says little about attention yet.")
    return out


def drive_section(drive: Path | Drive, out: Path, offline: Mapping[str, Mapping], which: str = "") -> list[str]:
    """Table III, its figure, the videos and the closed-loop claims, from a drive folder's episodes (or a `Drive`:
    its lines and how the text names them, as shipped rows keep them); `offline`: Table II's summaries of the same
    agents; `which`: a sentence on which runs drove."""
    if not isinstance(drive, Drive):
        drive = Drive(drive, DriveNames.of(drive, out), table3.collect([drive]))
    lines, names = drive.lines, drive.names
    table3_md = table3.write_table(lines, out / "table3.md")
    rows = table3.summarise(lines)
    figures.figure_driving(rows, out / "fig_driving.png")
    links = names.links
    return [
        "## Table III: closed-loop driving (beyond the paper)", "",
        f"Every agent drives the CoRL2017 suite in the synthetic world (`gazeattn drive`, {names.episodes}); "
        "hard, soft and dual agents get their attention from the intention-branched model online."
        + (f" {which}" if which else ""), "",
        table3_md, "",
        "![Closed-loop success and driving score](fig_driving.png)", "",
        *([f"Episode videos (attention overlay, command and controls): {', '.join(links)}", ""] if links else []),
        "### What the closed loop shows", "",
        *[f"- {line}" for line in drive_findings(lines, rows, offline)], "",
    ]


def attribution_section(folder: Path, out: Path, source: Path | None = None) -> list[str]:
    """Where the agents look: `gazeattn attribution`'s table and figure from `folder`, linked from `out`; `source`:
    the folder its table is read from (default `folder`; shipped rows hold a copy)."""
    path = (source or folder) / "attribution.md"
    if not path.is_file():
        raise DataError(path, "missing: run `gazeattn attribution --out` into this folder first (or drop attribution)")
    figure = os.path.relpath(folder / "fig_attribution.png", out)
    return ["## Where the agents look (beyond the paper)", "",
            path.read_text().replace("](fig_attribution.png)", f"]({figure})"), ""]


def cpu_model() -> str:
    """This machine's CPU model ("model name" of /proc/cpuinfo, else platform.processor())."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine_section(runs: Iterable[tuple[str, str, Path]], cpu: str | None = None) -> list[str]:
    """Where the digits come from: the CPU (`cpu`, default this machine's) and each agent run's trainer precision
    (its config.yaml); `runs`: (agent label, seed, run folder) of every agent run, in the order to list them."""
    used: dict[str, dict[str, list[str]]] = {}
    for label, seed, run in runs:
        precision = run_precision(run) or "not recorded"
        used.setdefault(precision, {}).setdefault(label, []).append(seed)
    listed = {p: ", ".join(f"{a} seeds {' '.join(s)}" for a, s in by.items()) for p, by in used.items()}
    precisions = "; ".join(f"{p} for {r}" for p, r in sorted(listed.items()))
    return [
        "## Where these digits come from", "",
        f"This report was written on a CPU {cpu or cpu_model()}. The agents' trainer precision (each run's config.yaml, "
        f"where gazeattn.precision put bf16-mixed if the device computes bf16 natively, else 32-true): {precisions}. "
        "Another CPU (other kernels, another thread count) or another precision gives other digits, and near a "
        "boundary another verdict. A claim whose verdict would differ between precisions cannot be checked within "
        "one run, so the precision is stated here, not varied.",
    ]


def report(
    gaze_runs: list[str],
    agents: list[str],
    seeds: list[int],
    logs: Path = Path("lightning_logs/demo"),
    out: Path = Path("reports/demo"),
    agent_run: str = "agents/{agent}/seed{seed}",
    examples_run: str = "gaze/intention",
    cil_root: Path = Path("data/demo/corl2017"),
    attention_root: Path | None = None,
    mask_split: str = "SeqVal",
    mask_frame: int = 120,
    lam: float = 0.5,
    speed_factor: float = 25.0,
    drive_run: str | None = None,
    attribution: str | None = None,
    notes: str = "",
    rows: Path | None = None,
    rows_out: Path | None = None,
) -> Path:
    """Write `<out>/report.md`: the verdict on each of the paper's claims, Table I, Table II (mean/std over seeds,
    intervals against raw), the learning speed, Figures 4, 5 and 7 as PNGs, and (given a drive) Table III.

    Args:
        gaze_runs: gaze run folders under `logs`, in Table I order.
        agents: agent names (raw, hard, soft, baseline, dual).
        seeds: the seeds of each agent.
        logs: the pipeline's run folder.
        out: the report folder.
        agent_run: an agent run's folder under `logs`, with {agent} and {seed}.
        examples_run: the gaze run whose test examples make Figure 5.
        cil_root: the CoRL2017 folder (Figure 4's frame, the image-blind rows).
        attention_root: its attention sidecars (default `<cil_root>/attention`).
        mask_split: split of the Figure 4 frame.
        mask_frame: index of the Figure 4 frame in that split.
        lam: lambda of the soft mask in Figure 4 (the soft agent's).
        speed_factor: the agents' speed scaling (for the image-blind rows of Table II).
        drive_run: the `gazeattn drive` folder under `logs` (its episodes.jsonl) for Table III (table3.md/.csv),
            its figure and the closed-loop claims; none: no Table III.
        attribution: the folder (under `out`, or absolute) where `gazeattn attribution` wrote where the agents
            look; none: no such section.
        notes: free text appended to the report (e.g. what was measured about run time).
        rows: a folder of shipped rows (`rows_out` of an earlier report) to read in place of `logs` and
            `cil_root` (gazeattn.reports.rows): the same tables and text, byte for byte, without runs or data;
            Figures 4 and 5 (frames of the data and of the gaze run) are then not drawn, only linked.
        rows_out: also write the rows this report reads into this folder.
    """
    what = "gazeattn report"
    args = {"gaze_runs": gaze_runs, "agents": agents, "seeds": seeds, "agent_run": agent_run, "lam": lam,
            "speed_factor": speed_factor, "drive_run": drive_run, "attribution": attribution, "notes": notes}
    inputs, rows_out = start_report(out, logs, cil_root, rows, rows_out, what, args)
    logs, out = inputs.logs, Path(out)
    out.mkdir(parents=True, exist_ok=True)
    gaze = table1.build([logs / r for r in gaze_runs])
    table1_md = table1.write(gaze, out / "table1.md")
    runs = [logs / agent_run.format(agent=a, seed=s) for a in agents for s in seeds]
    rows = collect(runs)
    hold_out = held_out_files(rows)
    rows += inputs.blind_rows(None, hold_out, speed_factor)
    versus = comparisons(rows)
    table2_md = write_table(rows, out / "table2.md", versus)
    summary = {str(e["agent"]): e for e in summarise(rows)}
    per_town = {t: {str(e["agent"]): e for e in summarise(rows, t)} for t in towns_of(rows)}

    blind = summary[BLIND_AGENTS[0]]
    on = inputs.curves(None, hold_out, {m: float(blind[f"{m}_mean"]) for m in ("mse", "mae")}, speed_factor)
    curves = {}
    tag = "test" if on.words == "test" else "val"
    fig7 = {column: f"fig7_{tag}_{column}.png" for column in ("mae", "mse")}
    for column, name in fig7.items():
        curves[column] = {a: [read_curve(logs / agent_run.format(agent=a, seed=s), column) for s in seeds]
                          for a in agents}
        figures.figure_curves(curves[column], out / name, ylabel=f"{on.words} task-weighted {column.upper()}",
                              title=f"{on.words.capitalize()} {column.upper()} during training (mean over seeds; "
                                    "band: min to max)",
                              levels={"image-blind (per-command mean)": float(on.floor[column])})
    speed = learning.build(curves["mae"], float(on.floor["mae"]), curves_on=on.split)
    if inputs.shipped:
        print("report: fig4_masks.png and fig5_predictions.png are not in the shipped rows (frames): linked, not drawn")
    else:
        image, attention, mean_map = _mask_example(Path(cil_root), mask_split, mask_frame,
                                                   None if attention_root is None else Path(attention_root))
        figures.figure_masks(image, attention, mean_map, lam, out / "fig4_masks.png")
        frames, predicted, truth = _examples(logs / examples_run)
        figures.figure_predictions(list(frames[:4]), list(predicted[:4]), list(truth[:4]),
                                   out / "fig5_predictions.png")
    cpu = inputs.cpu(cpu_model())
    drive = inputs.drive(drive_run, out) if drive_run else None
    attribution_at = out / attribution if attribution else None

    text = [
        "# gazeattn report", "",
        "Reproduction of Makrigiorgos et al. on the data the pipeline was given (the demo: the synthetic world).", "",
        "## The paper's claims: verdicts", "",
        "Each verdict is read off a 95% interval (gazeattn.stats; the rules: supported when the whole interval lies "
        "on the claim's side, contradicted when it lies wholly on the other, else undecided at this size), never off "
        "a point estimate; a claim of several comparisons is supported only if all are, contradicted if any is. "
        "The intervals are t intervals over seeds (docs/statistics.md: they cover 94-97% at 3 seeds and more in "
        "simulation); below 3 seeds a side a claim is \"too few seeds\". Each verdict holds its own 5% error; the "
        "last column holds 5% over the whole table (Holm's step-down on the claims' p-values, the family every "
        "measured claim). The intervals are in the tables below.", "",
        verdict_markdown(verdict_rows(gaze, versus, speed)), "",
        *machine_section(((a, str(s), logs / agent_run.format(agent=a, seed=s)) for a in agents for s in seeds),
                         cpu), "",
        "## Table I: gaze prediction", "", table1_md, "",
        "## Table II: driving agents (offline, test set)", "",
        "blind_mean predicts the mean training target of each command without looking at a frame; blind_speed "
        "the same with the speed output copied from the speed input. An agent that does not clearly beat them "
        "has not learned from the images, and comparing such agents says nothing about attention.", "",
        table2_md, "",
        "## Learning speed (Figure 7's curves)", "", learning.markdown(speed), "",
        "## Also measured", "",
        *[f"- {line}" for line in findings(summary, rows, per_town)], "",
        *(drive_section(drive, out, summary) if drive else []),
        *(attribution_section(attribution_at, out, inputs.attribution(attribution_at)) if attribution_at else []),
        "## Figures", "",
        f"Figure 7: {on.words} MAE of the agents during training (the line: the mean over seeds; the band: the "
        "seeds' range, min to max, at each validation); dashed: the image-blind predictor", "",
        f"![Figure 7]({fig7['mae']})", "", f"![Figure 7, MSE]({fig7['mse']})", "",
        f"Figure 4: one driving frame raw, soft (lambda {lam:g}), hard and baseline masked", "",
        "![Figure 4](fig4_masks.png)", "",
        "Figure 5: ground-truth (top) and predicted (bottom) attention on test frames", "",
        "![Figure 5](fig5_predictions.png)", "",
    ]
    path = write_report(out, text, notes, "report")
    if rows_out is not None:
        write_rows(rows_out, inputs, what, args, runs, [logs / r for r in gaze_runs], cpu, drive, attribution_at)
    return path


def write_report(out: Path, text: list[str], notes: str, label: str) -> Path:
    """`<out>/report.md` from its lines, the free-text notes last, written atomically; its path (printed)."""
    if notes:
        text = [*text, "## Notes", "", notes, ""]
    path = Path(out) / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(text))
    print(f"{label}: {path}")
    return path
