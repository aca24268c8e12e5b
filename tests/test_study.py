"""The study: `configs/study/pipeline.yaml` end to end at tiny sizes (2 sizes x raw, dual x 2 seeds), and the study
report on hand-made runs whose answers are known (a clear win of dual at the largest size only; a tie).

The pipeline runs as written but for its foreach lists (the sizes, agents and seeds: `--overrides` can only add
arguments, so the test writes the pipeline with shorter lists) and steps, frames, batches and episodes (the
overrides), with no loader or drive worker processes and without the fused gaze model (no claim reads it; the
configs' test parses it); every path, config and stage command is the study's. In this process (`--jobs 1`) it
took 30-42 s (22-28 CPU s) on this 2-core machine while other tests ran on it; `--jobs 2` took 77 s (each job a
process of its own: the start-ups outweigh these runs of a few steps)."""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from config_helpers import ROOT
from driving_helpers import write_cil_root
from test_comparison_tables import FRAMES, NOISE
from test_report import GAZE_RUNS as SEEDED_GAZE_RUNS
from test_report import _drive_lines, _runs, _verdicts
from test_shipped_rows import assert_same_report

from gazeattn.cli import main
from gazeattn.reports import study
from gazeattn.reports.report import CONTROL_CLAIM, DUAL_CLAIM, HARD_CLAIM, NOT_MEASURED, SOFT_CLAIM
from gazeattn.reports.table2 import Against
from gazeattn.runs import CURVE, TABLE2_ROW, read_table2_rows, write_table2_row, write_test_frames
from gazeattn.stats import VERDICTS, compare

ALLOWED = (*VERDICTS, NOT_MEASURED)
CLAIMS = ("IB best in Table I", "driving frames easier than traffic frames", DUAL_CLAIM, "dual learns faster",
          HARD_CLAIM, SOFT_CLAIM, CONTROL_CLAIM)

# --- the pipeline at tiny sizes -------------------------------------------------------------------------------

SYNTH = [
    "--recordings.frames", "24",
    "--recordings.sets", "[{prefix: Town01_s01, town: Town01, subject: s01, episodes: 2},"
                         " {prefix: Town01_val_s01, town: Town01, subject: s01, episodes: 1},"
                         " {prefix: Town01_test_s02, town: Town01, subject: s02, episodes: 1}]",
    "--cil.frames_per_file", "8", "--cil.chunk_files", "1",
    "--cil.train", "[{town: Town01, files: 2}, {town: Town01, files: 1}]",  # the last: the agents' validation
    "--cil.val", "[{town: Town01, files: 1}, {town: Town02, files: 1}]",
]  # fmt: skip
# one loader process: at these sizes a worker's start-up would cost more than its batches
STEPS = ["--trainer.val_check_interval", "1", "--trainer.limit_val_batches", "1", "--trainer.limit_test_batches", "1",
         "--trainer.enable_progress_bar", "false", "--data.init_args.num_workers", "0"]  # fmt: skip
GAZE_ARGS = [*STEPS, "--trainer.max_steps", "1", "--data.init_args.batch_size", "2"]
AGENTS = [*STEPS, "--trainer.max_steps", "2", "--data.init_args.batch_size", "4",
          "--data.init_args.val_files", "1"]  # 2 points on each curve
SIZES, TINY_AGENTS, SEEDS = [1, 2], ["raw", "dual"], [1, 2]  # SeqTrain's first 1 and 2 files: 8 and 16 frames
GAZE_RUNS = ["gaze/mean_map", "gaze/rgb_branch", "gaze/flow_branch", "gaze/intention"]
OVERRIDES = {
    "synth": SYNTH, "gaze_branches": GAZE_ARGS, "gaze_intention": GAZE_ARGS, "gaze_baselines": GAZE_ARGS,
    "attention": ["--data.init_args.batch_size", "8", "--trainer.enable_progress_bar", "false"],
    "agents": AGENTS,
    "drive": ["--tasks", "[straight]", "--conditions", "[training]", "--episodes", "1", "--max_steps", "3",
              "--workers", "1"],  # in this process: 2 workers' start-up is 3x this drive's 6 short episodes
    "attribution": ["--frames", "4", "--steps", "4"],
    "report": ["--sizes", json.dumps(SIZES), "--agents", json.dumps(TINY_AGENTS), "--seeds", json.dumps(SEEDS),
               "--gaze_runs", json.dumps(GAZE_RUNS), "--rows_out", "reports/study/rows"],  # the rows, to ship
}
# the stages run: all but the fused model (Table I's claims need IB and one other scored model, the mean map)
ONLY = ["synth", "prepare", "gaze_branches", "gaze_intention", "gaze_baselines", "attention", "agents", "drive",
        "attribution", "report"]


def run_tiny_study(workspace: Path, jobs: int = 1) -> float:
    """Run the tiny study in `workspace` (which holds the repository's configs); the seconds it took."""
    pipeline = _tiny_study(workspace)
    overrides = yaml.safe_dump(OVERRIDES, default_flow_style=True, width=10_000)
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(workspace)
        start = time.perf_counter()
        code = main(["demo", "--config", str(pipeline), "--overrides", overrides, "--only", json.dumps(ONLY),
                     "--jobs", str(jobs)])
        assert code == 0
    return time.perf_counter() - start


SEEDS_MORE = [*SEEDS, 3]  # the seeds pipeline: the tiny study's seeds (skipped as complete) and one more
SEEDS_OVERRIDES = {"agents_seeds": AGENTS, "drive_seeds": OVERRIDES["drive"],
                   "report_seeds": ["--sizes", json.dumps(SIZES[-1:]), "--agents", json.dumps(TINY_AGENTS),
                                    "--seeds", json.dumps(SEEDS_MORE), "--gaze_runs", json.dumps(GAZE_RUNS),
                                    "--rows_out", "reports/study_seeds/rows"]}


def run_tiny_seeds(workspace: Path) -> None:
    """configs/study/seeds.yaml at the tiny study's largest size with one more seed, after the tiny study."""
    config = yaml.safe_load((ROOT / "configs/study/seeds.yaml").read_text())
    stages = {s["name"]: s for s in config["stages"]}
    stages["agents_seeds"]["foreach"] = {"train_files": SIZES[-1:], "agent": TINY_AGENTS, "seed": SEEDS_MORE}
    stages["drive_seeds"]["foreach"] = {"train_files": SIZES[-1:]}
    pipeline = workspace / "seeds_pipeline.yaml"
    pipeline.write_text(yaml.safe_dump(config, sort_keys=False))
    overrides = yaml.safe_dump(SEEDS_OVERRIDES, default_flow_style=True, width=10_000)
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(workspace)
        assert main(["demo", "--config", str(pipeline), "--overrides", overrides, "--jobs", "1"]) == 0


def _tiny_study(folder: Path) -> Path:
    """configs/study/pipeline.yaml with the tiny foreach lists, in `folder`."""
    config = yaml.safe_load((ROOT / "configs/study/pipeline.yaml").read_text())
    stages = {s["name"]: s for s in config["stages"]}
    stages["agents"]["foreach"] = {"train_files": SIZES, "agent": TINY_AGENTS, "seed": SEEDS}
    config["stages"] = [s for s in config["stages"] if s["name"] != "agents_masks"]
    stages["drive"]["after"] = ["agents"]
    for name in ("drive", "attribution"):
        stages[name]["foreach"] = {"train_files": SIZES[-1:]}
    stages["gaze_baselines"]["foreach"] = {"model": ["mean_map"], "size": ["mean_map"]}
    path = folder / "study_pipeline.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


@dataclass(frozen=True)
class TinyStudy:
    """The tiny study's workspace after the study and the seeds pipeline, and what the study left before the seeds
    pipeline ran: its agent runs, the largest size's `.done` times and its times.md."""

    workspace: Path
    runs: list[str]
    done: dict[Path, int]
    study_times: str


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory) -> TinyStudy:
    """The tiny study, then the seeds pipeline on its roots (one run for the module's tests: ~30-40 s)."""
    workspace = tmp_path_factory.mktemp("study")
    (workspace / "configs").symlink_to(ROOT / "configs", target_is_directory=True)
    run_tiny_study(workspace, jobs=1)
    logs = workspace / "lightning_logs/study"
    runs = sorted(p.parent.relative_to(logs).as_posix() for p in logs.glob("agents/*/*/*/" + TABLE2_ROW))
    done = {p: p.stat().st_mtime_ns for p in logs.glob(f"agents/files{SIZES[-1]}/*/seed*/.done")}
    study_times = (logs / "pipeline/times.md").read_text()
    run_tiny_seeds(workspace)
    return TinyStudy(workspace, runs, done, study_times)


def test_the_study_pipeline_runs_at_tiny_sizes(tiny_study):
    workspace = tiny_study.workspace
    logs, out = workspace / "lightning_logs/study", workspace / "reports/study"
    assert tiny_study.runs == [f"agents/files{n}/{a}/seed{s}" for n in SIZES for a in sorted(TINY_AGENTS)
                               for s in SEEDS]
    for n in SIZES:  # each run trained on its size's first files: 8 frames a file
        assert read_table2_rows(logs / f"agents/files{n}/dual/seed2" / TABLE2_ROW)[0]["train_frames"] == 8 * n
    drove = {json.loads(line)["run"] for line in (logs / "drive/episodes.jsonl").read_text().splitlines()}
    assert {Path(r).parent.parent.name for r in drove if "/agents/" in r} == {f"files{SIZES[-1]}"}  # the largest only
    assert (out / "fig_versus_size.png").stat().st_size > 0 and (out / "versus_size.csv").is_file()
    text = (out / "report.md").read_text()
    verdicts = _verdicts(text)
    labels = [f"{8 * n} frames" for n in SIZES]
    assert list(verdicts) == [*CLAIMS[:2], *(f"{c} — {size}" for c in CLAIMS[2:]
                                             for size in (*labels, study.EVERY_SIZE))]
    assert all(v[0] in ALLOWED for v in verdicts.values())
    assert verdicts[f"{SOFT_CLAIM} — {study.EVERY_SIZE}"][0] == NOT_MEASURED  # no soft runs here
    assert "![MAE difference to raw against training frames](fig_versus_size.png)" in text
    assert "Dual's gain over raw appears" in text or "At no training-set size studied" in text
    assert "## Table III" in text and "## Where these digits come from" in text and "dual (16 frames) seeds 1 2" in text
    assert "Every run trained 2 steps, the same at every size" in text
    assert "## Where the agents look" in text and "](attribution/fig_attribution.png)" in text
    assert "| raw | 2 | 4 |" in text  # the largest size's two seeds, 4 frames each

    # the seeds pipeline on the same roots: the study's runs kept, one more seed of each agent at the largest size
    # trained, every seed driven (seeds 1-2 as the study's drive drove them, line for line), a report
    done, study_times = tiny_study.done, tiny_study.study_times
    assert (logs / "pipeline/times.md").read_text() == study_times  # the seeds' times beside the study's
    assert "| agents_seeds | 6 | 2 |" in (logs / "pipeline/times_seeds.md").read_text()
    assert {p: p.stat().st_mtime_ns for p in done} == done and len(done) == len(TINY_AGENTS) * len(SEEDS)
    assert all((logs / f"agents/files{SIZES[-1]}/{a}/seed3" / TABLE2_ROW).is_file() for a in TINY_AGENTS)
    assert not (logs / f"agents/files{SIZES[0]}/raw/seed3").exists()
    lines = {name: [json.loads(line) for line in (logs / name / "episodes.jsonl").read_text().splitlines()]
             for name in ("drive", "drive_seeds")}
    assert {(r["agent"], r["agent_seed"]) for r in lines["drive_seeds"]} == {
        ("expert", None), ("blind", None), *((a, s) for a in TINY_AGENTS for s in SEEDS_MORE)}

    def studied(name: str) -> list[str]:
        return sorted(json.dumps(r, sort_keys=True) for r in lines[name] if r["agent_seed"] in SEEDS)

    assert studied("drive_seeds") == studied("drive") and len(studied("drive")) == 2 * len(SEEDS)
    text = (workspace / "reports/study_seeds/report.md").read_text()
    assert "Agents raw, dual, 3 seeds each, at one training-set size (16 frames: the first files of SeqTrain)" in text
    assert "dual (16 frames) seeds 1 2 3" in text and "## Table III" in text and "## Where the agents look" not in text



def _without_rows_out(args: list[str]) -> list[str]:
    at = args.index("--rows_out")
    return args[:at] + args[at + 2:]


def test_the_study_reports_from_their_shipped_rows_alone_are_byte_equal(tiny_study, tmp_path, monkeypatch):
    """A fresh clone holding the rows alone (no lightning_logs, no data) writes both reports' tables and text
    again, byte for byte; the per-frame errors travel compressed."""
    reports = tiny_study.workspace / "reports"
    clone = tmp_path / "clone"
    clone.mkdir()
    (clone / "configs").symlink_to(ROOT / "configs", target_is_directory=True)
    for name in ("study", "study_seeds"):
        shutil.copytree(reports / name / "rows", clone / "shipped" / name)
    rows = clone / "shipped/study"
    assert sorted(p.relative_to(rows).as_posix() for p in rows.glob("agents/files2/dual/seed1/*")) == [
        "agents/files2/dual/seed1/config.yaml", "agents/files2/dual/seed1/table2_row.csv",
        "agents/files2/dual/seed1/test_frames.npz", "agents/files2/dual/seed1/val_curve.csv"]
    assert yaml.safe_load((rows / "agents/files2/dual/seed1/config.yaml").read_text())["data"] == {
        "init_args": {"val_files": 1}}  # the validation file the image-blind floor leaves out
    assert {p.parent.name for p in rows.glob("blind/*/floor.json")} == {f"files{n}" for n in SIZES}
    with np.load(rows / "agents/files2/dual/seed1/test_frames.npz") as f:
        assert f.zip.infolist()[0].compress_type == 8  # deflated: np.savez_compressed
    monkeypatch.chdir(clone)
    assert main(["study-report", "--config", "configs/study/report.yaml", *_without_rows_out(OVERRIDES["report"]),
                 "--rows", "shipped/study"]) == 0
    assert main(["study-report", "--config", "configs/study/report.yaml", "--config",
                 "configs/study/report_seeds.yaml", *_without_rows_out(SEEDS_OVERRIDES["report_seeds"]),
                 "--rows", "shipped/study_seeds"]) == 0
    assert not (clone / "lightning_logs").exists() and not (clone / "data").exists()
    for name in ("study", "study_seeds"):
        assert_same_report(reports / name, clone / "reports" / name)
    assert "## Table III" in (clone / "reports/study/report.md").read_text()
    assert (clone / "reports/study/fig_versus_size.png").stat().st_size > 0  # drawn again from the rows


# --- the report on hand-made runs -----------------------------------------------------------------------------

RAW = (0.0200, 0.0210, 0.0190)
WIN = (0.0150, 0.0160, 0.0140)  # 25% below raw in every seed: a clear win


def _study_runs(logs: Path, maes: dict[int, dict[str, tuple[float, ...]]], frames_per_file: int = 20) -> None:
    """Agent runs at logs/agents/files<N>/<agent>/seed<k>: the rows (with train_frames), test frames, curves
    (the last point the run's MAE) and config of runs with the given MAE per size, agent and seed."""
    for files, agents in maes.items():
        for agent, values in agents.items():
            for seed, mae in enumerate(values, 1):
                run = logs / f"agents/files{files}/{agent}/seed{seed}"
                write_table2_row(run, {"agent": agent, "seed": seed, "step": 400,
                                       "train_frames": frames_per_file * files, "mse": 2 * mae, "mae": mae})
                write_test_frames(run, {"ae": mae + NOISE, "se": 2 * mae + NOISE, "command": np.zeros(FRAMES),
                                        "town": np.full(FRAMES, -1)}, [])
                (run / CURVE).write_text(f"step,mse,mae\n50,0.1,0.05\n400,{2 * mae},{mae}\n")
                (run / "config.yaml").write_text("trainer:\n  precision: 32-true\n")


def _report(tmp_path: Path, maes: dict, drive: bool = False) -> str:
    logs, cil = tmp_path / "logs", tmp_path / "corl"
    _runs(logs)  # the gaze runs of tests/test_report.py (IB best, driving easier)
    _study_runs(logs, maes)
    write_cil_root(cil, train_files=max(maes), val_files=1, rows=20)
    if drive:
        (logs / "drive").mkdir(parents=True)
        (logs / "drive/episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in _drive_lines()))
    agents = list(next(iter(maes.values())))
    path = study.study_report(gaze_runs=SEEDED_GAZE_RUNS, agents=agents, seeds=[1, 2, 3], sizes=sorted(maes), logs=logs,
                              out=tmp_path / "out", cil_root=cil, drive_run="drive" if drive else None)
    return path.read_text()


def _answer(text: str) -> list[str]:
    return [line[2:] for line in text.split("## The answer")[1].split("\n## ")[0].splitlines()
            if line.startswith("- ")]


def test_a_clear_win_of_dual_at_the_largest_size_only_is_named_with_that_size(tmp_path):
    level = {"raw": RAW, "dual": RAW, "dual_raw": RAW, "hard": RAW}  # dual ties raw and dual_raw...
    maes = {1: level, 2: level, 3: {**level, "dual": WIN}}  # ... but at 60 frames, where it wins
    text = _report(tmp_path, maes, drive=True)
    vs_raw, paper, vs_control = _answer(text)
    assert vs_raw.startswith("Dual's gain over raw appears at the largest size only, 60 frames: ")
    assert "20 frames: +0.0% [" in vs_raw and "60 frames: -25.0% [" in vs_raw
    assert vs_control.startswith("Dual's gain over dual_raw appears at the largest size only, 60 frames")
    assert paper.endswith("is ruled out at 20 frames and 40 frames (the interval lies wholly above it) and stays "
                          "inside the interval at 60 frames.")
    verdicts = _verdicts(text)
    assert [verdicts[f"{DUAL_CLAIM} — {n} frames"][0] for n in (20, 40, 60)] == [
        "undecided at this size", "undecided at this size", "supported"]
    overall = verdicts[f"{DUAL_CLAIM} — {study.EVERY_SIZE}"]
    assert overall[0] == "undecided at this size"  # the verdict over sizes only where every size agrees
    assert overall[1] == ("Per size: 20 frames undecided at this size; 40 frames undecided at this size; "
                          "60 frames supported.")
    assert overall[2] == "the sizes disagree: see each size's row"
    assert verdicts[f"{CONTROL_CLAIM} — 60 frames"][0] == "supported"
    assert verdicts["IB best in Table I"][0] == "supported"  # Table I's claims once, from the gaze runs
    glance = text.split("Verdicts at a glance")[1].split("## ")[0]
    assert (f"| {DUAL_CLAIM} | undecided at this size | undecided at this size | supported | undecided at this "
            "size |") in glance
    assert "| IB best in Table I | — | — | — | supported |" in glance
    table = text.split("## Each agent against raw, by training-set size")[1].split("\n## ")[0]
    assert "| MAE against | 20 frames | 40 frames | 60 frames |" in table
    assert "| dual vs raw | +0.0% [" in table and "below raw: supported |" in table
    assert "| dual vs dual_raw |" in table
    for name in ("fig_versus_size.png", "fig7_files1.png", "fig7_files3.png", "table2_files2.md", "table1.md",
                 "table3.md", "fig_driving.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    assert "### 60 frames (3 files of SeqTrain; trained steps: 400)" in text
    assert "Every run trained 400 steps, the same at every size: a fixed compute budget per run" in text
    assert "## Table III" in text and "At the largest training-set size only (60 frames)" in text
    assert "hard (20 frames) seeds 1 2 3" in text and "32-true for raw (20 frames) seeds 1 2 3" in text
    rows = (tmp_path / "out/versus_size.csv").read_text().splitlines()
    assert rows[0].startswith("comparison,train_files,train_frames,mae_rel,mae_rel_low,mae_rel_high")
    assert any(r.startswith("dual,3,60.0,-0.25") for r in rows)


def test_a_tie_at_every_size_is_undecided_and_no_size_is_named(tmp_path):
    level = {"raw": RAW, "dual": RAW}
    text = _report(tmp_path, {1: level, 4: level})
    vs_raw, paper, vs_control = _answer(text)
    assert vs_raw.startswith("At no training-set size studied is dual's test MAE clearly below raw's")
    assert "20 frames: +0.0% [" in vs_raw and "80 frames: +0.0% [" in vs_raw and "undecided at this size" in vs_raw
    assert vs_control.startswith("Dual against dual_raw: not measured at any size")
    assert paper == ("A gain as large as the paper's (-25.5% MAE) is ruled out at every size measured: each interval "
                     "of dual against raw lies wholly above it (20 frames and 80 frames).")
    verdicts = _verdicts(text)
    for size in ("20 frames", "80 frames", study.EVERY_SIZE):
        assert verdicts[f"{DUAL_CLAIM} — {size}"][0] == "undecided at this size"
        assert verdicts[f"{CONTROL_CLAIM} — {size}"][0] == NOT_MEASURED
    assert verdicts[f"{DUAL_CLAIM} — 20 frames"][2].startswith("the estimate sits on the claim's boundary")
    assert verdicts[f"{CONTROL_CLAIM} — {study.EVERY_SIZE}"][1].startswith("Per size: 20 frames not measured here")


def _size(files: int, dual: tuple[float, ...] | None) -> study.Size:
    c = None if dual is None else compare("dual vs raw mae", list(dual), list(RAW), claim="below")
    versus = {"dual": {"mae": Against("dual", "raw", "mae", "below", c, "no rows" if c is None else "")}}
    return study.Size(files, 1000.0 * files, [], versus, {}, {}, None, [])


@pytest.mark.parametrize(("duals", "where"), [
    ((WIN, WIN, WIN), "at every size studied (1,000 frames to 4,000 frames)"),
    ((RAW, WIN, WIN), "from 2,000 frames on (2,000 frames and 4,000 frames)"),
    ((WIN, RAW, RAW), "at 1,000 frames only"),
    ((RAW, RAW, WIN), "at the largest size only, 4,000 frames"),
    ((None, RAW, WIN), "at the largest size only, 4,000 frames"),
])
def test_the_answer_names_the_sizes_where_dual_wins(duals, where):
    sentence = study.gain_sentence([_size(n, d) for n, d in zip((1, 2, 4), duals, strict=True)])
    assert sentence.startswith(f"Dual's gain over raw appears {where}: ")


@pytest.mark.parametrize(("duals", "sentence"), [
    ((RAW, RAW, RAW), "is ruled out at every size measured: each interval of dual against raw lies wholly above it "
                      "(1,000 frames, 2,000 frames and 4,000 frames)."),
    ((WIN, WIN, WIN), "stays inside the interval at every size measured."),  # -25% [about -29, -21]
    ((RAW, None, WIN), "is ruled out at 1,000 frames (the interval lies wholly above it) and stays inside the "
                       "interval at 4,000 frames."),
])
def test_the_answer_says_where_a_gain_of_the_papers_size_is_ruled_out(duals, sentence):
    sizes = [_size(n, d) for n, d in zip((1, 2, 4), duals, strict=True)]
    assert study.paper_size_sentence(sizes) == f"A gain as large as the paper's (-25.5% MAE) {sentence}"
    win = sizes[-1].versus["dual"]["mae"].comparison
    assert (win.rel_low < study.PAPER_DUAL < win.rel_high) == (duals[-1] is WIN)
