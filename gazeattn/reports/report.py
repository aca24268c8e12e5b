"""`gazeattn report`: Table I, Table II, Figures 4, 5 and 7 and (given a drive) Table III from the runs of a pipeline,
in one Markdown file."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import h5py
import numpy as np

from gazeattn.data.sidecars import read_mean_map as read_sidecar_mean_map
from gazeattn.data.sidecars import read_sidecar_row
from gazeattn.driving.drive import EPISODES, VIDEOS
from gazeattn.errors import DataError
from gazeattn.io import atomic_path
from gazeattn.reports import figures, table3
from gazeattn.reports.blind import BLIND_AGENTS
from gazeattn.reports.table1 import table1 as write_table1
from gazeattn.reports.table2 import (
    blind_fraction,
    blind_table_rows,
    collect,
    summarise,
    towns_of,
    write_table,
)
from gazeattn.runs import EXAMPLES, read_curve, read_table1_row, table1_row_file


def _mask_example(cil_root: Path, split: str, frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    attention = read_sidecar_row(cil_root / "attention", split, source, frame).astype(np.float32)
    return image, attention, read_sidecar_mean_map(cil_root / "attention")


def _examples(run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    path = run / EXAMPLES
    if not path.is_file():
        raise DataError(path, "missing: run `gazeattn test` on this gaze model first")
    with h5py.File(path, "r") as f:
        return f["frames"][()], f["predicted"][()], f["ground_truth"][()]


def _fmt_change(new: float, old: float) -> str:
    return "n/a" if not (old and math.isfinite(new) and math.isfinite(old)) else f"{100 * (new / old - 1):+.1f}%"


CLEAR_WIN = 0.5  # an agent whose MAE is at most this fraction of the blind predictor's has learned from the frames


def findings(gaze: dict[str, dict], agents: dict[str, dict], towns: dict[str, dict[str, dict]] | None = None) -> list[str]:
    """The paper's claims, checked against the measured numbers (reported as measured, whatever they are);
    `towns`: the agents' summaries per test town."""
    lines = []
    ib, plain, mean = gaze.get("Intention-Branched DR(eye)VE"), gaze.get("DR(eye)VE"), gaze.get("Mean fixation map")
    for suffix, frames in (("", "all frames"), ("_driving", "driving frames")):
        kld, cc = f"kld{suffix}", f"cc{suffix}"
        for other, name, verb in ((plain, "plain DR(eye)VE", "the paper's ordering"), (mean, "the mean fixation map", "beating the mean map")):
            if ib and other:
                holds = ib[kld] < other[kld] and ib[cc] > other[cc]
                lines.append(f"Intention-branched vs {name} ({frames}): KLD {ib[kld]:.3f} vs {other[kld]:.3f}, "
                             f"CC {ib[cc]:.3f} vs {other[cc]:.3f}: {verb} {'holds' if holds else 'does not hold'}.")
    if ib:
        lines.append(f"Driving frames vs all frames (intention-branched): KLD {ib['kld_driving']:.3f} vs {ib['kld']:.3f}.")
    raw, blind = agents.get("raw"), agents.get(BLIND_AGENTS[0])
    if blind:
        learned = []
        for name, a in agents.items():
            if name in BLIND_AGENTS:
                continue
            fraction = blind_fraction(a, blind)
            learned.append(fraction <= CLEAR_WIN)
            lines.append(f"{name}: test MAE {a['mae_mean']:.4f}, {fraction:.2f}x the image-blind predictor's "
                         f"({blind['mae_mean']:.4f}: the per-command mean of the training targets).")
        if learned and not all(learned):
            lines.append(f"Not every agent beats the image-blind predictor clearly (at most {CLEAR_WIN:g}x its MAE): "
                         "where they do not, they learned little from the frames, and a comparison between agents "
                         "measures noise, not attention.")
    if raw:
        for name, claim in (("dual", "below raw"), ("hard", "close to raw"), ("baseline", "far above raw"),
                            ("soft", "close to raw")):
            if name in agents:
                a = agents[name]
                lines.append(f"{name} vs raw test MAE: {a['mae_mean']:.4f} vs {raw['mae_mean']:.4f} "
                             f"({_fmt_change(a['mae_mean'], raw['mae_mean'])}; MSE "
                             f"{_fmt_change(a['mse_mean'], raw['mse_mean'])}); the paper finds it {claim}.")
    for town, per in (towns or {}).items():
        cells = ", ".join(f"{name} {e['mae_mean']:.4f}" for name, e in per.items())
        lines.append(f"Test MAE in {town} alone: {cells}.")
    dual, control = agents.get("dual"), agents.get("dual_raw")
    if raw and dual and control:
        gain, spread = raw["mae_mean"] - dual["mae_mean"], max(dual["mae_std"], control["mae_std"])
        survives = dual["mae_mean"] + spread < control["mae_mean"]
        lines.append(f"Capacity control: dual {dual['mae_mean']:.4f} vs dual_raw (the same net, raw frames on both "
                     f"stacks) {control['mae_mean']:.4f} vs raw {raw['mae_mean']:.4f}: the dual agent's "
                     f"{'gain' if gain > 0 else 'difference'} over raw "
                     f"{'survives' if survives else 'does not survive'} the control (beyond the seeds' spread "
                     f"{spread:.4f}: {'yes' if survives else 'no'}).")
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
    trained = [n for n in rows if n not in ("expert", "blind")]
    raw = rows.get("raw")
    if raw:
        for name in trained:
            if name != "raw":
                e = rows[name]
                spread = max(float(e["success_rate_std"]), float(raw["success_rate_std"]))
                gap = float(e["success_rate_mean"]) - float(raw["success_rate_mean"])
                verdict = ("within the seeds' spread" if abs(gap) <= spread else
                           ("better than raw" if gap > 0 else "worse than raw"))
                out.append(f"{name} vs raw in closed loop: success {e['success_rate_mean']:.0f}% vs "
                           f"{raw['success_rate_mean']:.0f}% ({gap:+.0f} points, spread {spread:.0f}): {verdict}.")
    both = [n for n in trained if n in offline]
    if len(both) > 1:
        by_mae = sorted(both, key=lambda n: float(offline[n]["mae_mean"]))
        by_driving = sorted(both, key=lambda n: (-float(rows[n]["success_rate_mean"]),
                                                 -float(rows[n]["driving_score_mean"])))
        agree = by_mae[0] == by_driving[0]
        out.append(f"Offline order (test MAE, best first): {', '.join(by_mae)}; closed-loop order (success, then "
                   f"driving score): {', '.join(by_driving)}. The offline best is {'also' if agree else 'not'} the "
                   f"best driver{'' if agree else ': offline error is a weak predictor of driving (Codevilla et al. 2018)'}.")
        if all(float(rows[n]["success_rate_mean"]) == 0 for n in both):
            out.append("No trained agent reaches a goal: the closed loop ranks them by route completion and "
                       "infractions alone, and says little about attention yet.")
    return out


def _drive_section(drive: Path, out: Path, offline: Mapping[str, Mapping]) -> list[str]:
    """Table III, its figure, the videos and the closed-loop claims, from a drive folder's episodes."""
    lines = table3.collect([drive])
    table3_md = table3.write_table(lines, out / "table3.md")
    rows = table3.summarise(lines)
    figures.figure_driving(rows, out / "fig_driving.png")
    videos = sorted((drive / VIDEOS).glob("*.mp4"))
    links = [f"[{v.stem}]({os.path.relpath(v, out)})" for v in videos]
    return [
        "## Table III: closed-loop driving (beyond the paper)", "",
        f"Every agent drives the CoRL2017 suite in the synthetic world (`gazeattn drive`, {drive / EPISODES}); "
        "hard, soft and dual agents get their attention from the intention-branched model online.", "",
        table3_md, "",
        "![Closed-loop success and driving score](fig_driving.png)", "",
        *([f"Episode videos (attention overlay, command and controls): {', '.join(links)}", ""] if links else []),
        "### What the closed loop shows", "",
        *[f"- {line}" for line in drive_findings(lines, rows, offline)], "",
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
    mask_split: str = "SeqVal",
    mask_frame: int = 120,
    lam: float = 0.5,
    speed_factor: float = 25.0,
    drive_run: str | None = None,
    notes: str = "",
) -> Path:
    """Write `<out>/report.md` with Table I, Table II (mean/std over seeds) and Figures 4, 5 and 7 as PNGs.

    Args:
        gaze_runs: gaze run folders under `logs`, in Table I order.
        agents: agent names (raw, hard, soft, baseline, dual).
        seeds: the seeds of each agent.
        logs: the pipeline's run folder.
        out: the report folder.
        agent_run: an agent run's folder under `logs`, with {agent} and {seed}.
        examples_run: the gaze run whose test examples make Figure 5.
        cil_root: the CoRL2017 folder with its attention sidecars (Figure 4).
        mask_split: split of the Figure 4 frame.
        mask_frame: index of the Figure 4 frame in that split.
        lam: lambda of the soft mask in Figure 4 (the soft agent's).
        speed_factor: the agents' speed scaling (for the image-blind rows of Table II).
        drive_run: the `gazeattn drive` folder under `logs` (its episodes.jsonl) for Table III (table3.md/.csv),
            its figure and the closed-loop claims; none: no Table III.
        notes: free text appended to the report (e.g. what was measured about run time).
    """
    logs, out, cil_root = Path(logs), Path(out), Path(cil_root)
    out.mkdir(parents=True, exist_ok=True)
    table1_md = write_table1([logs / r for r in gaze_runs], out / "table1.md")
    gaze = {}
    for r in gaze_runs:
        row = read_table1_row(table1_row_file(logs / r))
        gaze[str(row["model"])] = row
    runs = [logs / agent_run.format(agent=a, seed=s) for a in agents for s in seeds]
    rows = collect(runs) + blind_table_rows(cil_root, speed_factor)
    table2_md = write_table(rows, out / "table2.md")
    summary = {str(e["agent"]): e for e in summarise(rows)}
    per_town = {t: {str(e["agent"]): e for e in summarise(rows, t)} for t in towns_of(rows)}

    blind = summary[BLIND_AGENTS[0]]
    for column, name in (("mae", "fig7_test_mae.png"), ("mse", "fig7_test_mse.png")):
        curves = {a: [read_curve(logs / agent_run.format(agent=a, seed=s), column) for s in seeds] for a in agents}
        figures.figure_curves(curves, out / name, ylabel=f"test task-weighted {column.upper()}",
                              title=f"Test {column.upper()} during training (mean ± std over seeds)",
                              levels={"image-blind (per-command mean)": float(blind[f"{column}_mean"])})
    image, attention, mean_map = _mask_example(cil_root, mask_split, mask_frame)
    figures.figure_masks(image, attention, mean_map, lam, out / "fig4_masks.png")
    frames, predicted, truth = _examples(logs / examples_run)
    figures.figure_predictions(list(frames[:4]), list(predicted[:4]), list(truth[:4]), out / "fig5_predictions.png")

    text = [
        "# gazeattn report", "",
        "Reproduction of Makrigiorgos et al. on the data the pipeline was given (the demo: the synthetic world).", "",
        "## Table I: gaze prediction", "", table1_md, "",
        "## Table II: driving agents (offline, test set)", "",
        "blind_mean predicts the mean training target of each command without looking at a frame; blind_speed "
        "the same with the speed output copied from the speed input. An agent that does not clearly beat them "
        "has not learned from the images, and comparing such agents says nothing about attention.", "",
        table2_md, "",
        "## What the paper claims, against what was measured", "",
        *[f"- {line}" for line in findings(gaze, summary, per_town)], "",
        *(_drive_section(logs / drive_run, out, summary) if drive_run else []),
        "## Figures", "",
        "Figure 7: test MAE of the agents during training (mean ± std over seeds); dashed: the image-blind "
        "predictor", "",
        "![Figure 7](fig7_test_mae.png)", "", "![Figure 7, MSE](fig7_test_mse.png)", "",
        f"Figure 4: one driving frame raw, soft (lambda {lam:g}), hard and baseline masked", "",
        "![Figure 4](fig4_masks.png)", "",
        "Figure 5: ground-truth (top) and predicted (bottom) attention on test frames", "",
        "![Figure 5](fig5_predictions.png)", "",
    ]
    if notes:
        text += ["## Notes", "", notes, ""]
    path = out / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(text))
    print(f"report: {path}")
    return path
