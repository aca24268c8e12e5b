"""Shipped rows: `gazeattn report --rows_out` writes what the report read; `--rows` writes the same tables and
text again, byte for byte, with the runs and the data gone. (The study's report: tests/test_study.py, on the
tiny study's rows.)"""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_report import AGENTS, GAZE_RUNS, SEEDS, _drive_lines, _pipeline_outputs

from gazeattn import ownership
from gazeattn.errors import DataError, GazeattnError
from gazeattn.reports import report as report_module
from gazeattn.reports.rows import MANIFEST
from gazeattn.reports.study import study_report
from gazeattn.runs import read_test_frames


def tables_and_texts(out: Path) -> dict[str, bytes]:
    """Every .md and .csv a report wrote in `out` (not the rows or the attribution stage's folder), by name."""
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.suffix in (".md", ".csv") and p.relative_to(out).parts[0] not in ("rows", "attribution")}


def assert_same_report(original: Path, again: Path) -> None:
    """The report in `again` is the one in `original`: the same .md and .csv files, byte for byte."""
    want, got = tables_and_texts(original), tables_and_texts(again)
    assert "report.md" in want and sorted(got) == sorted(want)
    for name, data in want.items():
        assert got[name] == data, name


ATTRIBUTION = "| agent | inside the gaze map |\n|---|---|\n| dual | 0.61 |\n\n![where](fig_attribution.png)\n"


def _demo(tmp_path: Path) -> tuple[Path, Path, dict]:
    """A demo pipeline's outputs with a drive (one video) and an attribution table: (logs, CoRL2017, args)."""
    logs, cil = _pipeline_outputs(tmp_path)
    (logs / "drive/videos").mkdir(parents=True)
    (logs / "drive/episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in _drive_lines()))
    (logs / "drive/videos/expert.mp4").write_bytes(b"mp4")
    ownership.claim(tmp_path / "out", "test")
    (tmp_path / "out/attribution").mkdir()
    (tmp_path / "out/attribution/attribution.md").write_text(ATTRIBUTION)
    args = {"gaze_runs": GAZE_RUNS, "agents": AGENTS, "seeds": SEEDS, "examples_run": "gaze/ib", "mask_frame": 25,
            "drive_run": "drive", "attribution": "attribution", "notes": "timed nowhere"}
    return logs, cil, args


def test_the_demo_report_from_its_rows_alone_is_byte_equal(tmp_path, monkeypatch):
    logs, cil, args = _demo(tmp_path)
    out = tmp_path / "out"
    report_module.report(**args, logs=logs, out=out, cil_root=cil, rows_out=out / "rows")
    rows = out / "rows"
    assert (out / "fig4_masks.png").is_file() and (out / "fig5_predictions.png").is_file()
    # what the rows hold: each run's row, frames, curve and trimmed config, the gaze rows, the drive, the floor
    run = rows / "agents/dual/seed2"
    assert sorted(p.name for p in run.iterdir()) == ["config.yaml", "table2_row.csv", "test_frames.npz",
                                                     "val_curve.csv"]
    assert yaml.safe_load((run / "config.yaml").read_text()) == {"trainer": {"precision": "bf16-mixed"}}
    np.testing.assert_array_equal(read_test_frames(run)["ae"], read_test_frames(logs / "agents/dual/seed2")["ae"])
    assert (rows / "gaze/ib/seed2/test_scores.npz").is_file() and not (rows / "drive/episodes.jsonl").exists()
    with gzip.open(rows / "drive/episodes.jsonl.gz") as f:  # the lines as the report read them
        assert [json.loads(line) for line in f] == _drive_lines()
    assert (rows / "attribution/attribution.md").read_text() == ATTRIBUTION
    assert (rows / "blind/all_files/table2_row.csv").is_file() and not (rows / "drive/videos").exists()
    floor = json.loads((rows / "blind/all_files/floor.json").read_text())
    assert floor["hold_out"] == 0 and floor["curves"]["words"] == "test"
    assert json.loads((rows / MANIFEST).read_text())["drive"]["links"] == ["[expert](../logs/drive/videos/expert.mp4)"]

    # a fresh folder: the rows alone, the runs and the data gone
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    shutil.copytree(rows, fresh / "rows")
    shutil.rmtree(logs)
    shutil.rmtree(cil)
    monkeypatch.chdir(fresh)
    path = report_module.report(**args, logs=Path("lightning_logs/demo"), out=Path("reports/demo"),
                                cil_root=Path("data/none"), rows=Path("rows"))
    assert_same_report(out, fresh / "reports/demo")
    text = path.read_text()
    assert "![Figure 4](fig4_masks.png)" in text and "](../logs/drive/videos/expert.mp4)" in text
    assert not (fresh / "reports/demo/fig4_masks.png").exists()  # frames: not in the rows
    assert (fresh / "reports/demo/fig7_test_mae.png").stat().st_size > 0  # the curves are


def test_rows_refuse_other_arguments_and_a_second_export_replaces_the_first(tmp_path):
    logs, cil, args = _demo(tmp_path)
    out, rows = tmp_path / "out", tmp_path / "rows"
    report_module.report(**args, logs=logs, out=out, cil_root=cil, rows_out=rows)
    with pytest.raises(DataError, match=r"rows.json: args.seeds: the rows are of \[1, 2, 3\], this report asks"):
        report_module.report(**{**args, "seeds": [1, 2]}, out=tmp_path / "again", rows=rows)
    with pytest.raises(DataError, match="command: written by 'gazeattn report', read by 'gazeattn study-report'"):
        study_report(gaze_runs=GAZE_RUNS, agents=AGENTS, seeds=SEEDS, sizes=[1], out=tmp_path / "s", rows=rows)
    # two seeds now: the export is the new one alone (seed 3's folders gone), written whole
    report_module.report(**{**args, "seeds": [1, 2]}, logs=logs, out=out, cil_root=cil, rows_out=rows)
    assert not (rows / "agents/raw/seed3").exists() and (rows / "agents/raw/seed2/table2_row.csv").is_file()
    assert json.loads((rows / MANIFEST).read_text())["args"]["seeds"] == [1, 2]
    assert not list(tmp_path.glob(".rows.*"))  # no temporary or old folder left beside it
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(GazeattnError, match="holds files gazeattn did not write"):
        report_module.report(**args, logs=logs, out=out, cil_root=cil, rows_out=foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    with pytest.raises(GazeattnError, match="rows_out holds files that are no report's rows"):
        report_module.report(**args, logs=logs, out=out, cil_root=cil, rows_out=out)  # the report's own folder
    assert (out / "report.md").is_file()
