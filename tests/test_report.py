"""The report: tables, figures and claims from the files the runs wrote; the Figure 5 examples callback."""

import json
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
import torch
from driving_helpers import write_attention, write_cil_root, write_mean_map

from gazeattn.callbacks.test_examples import SaliencyTestExamples
from gazeattn.errors import DataError
from gazeattn.overlays import overlay
from gazeattn.reports import report as report_module
from gazeattn.reports.blind import blind_rows
from gazeattn.runs import CURVE as CURVE_FILE
from gazeattn.runs import EXAMPLES as EXAMPLES_FILE
from gazeattn.runs import write_table1_row, write_table2_row

GAZE = {"gaze/mean": ("Mean fixation map", 1.30, 0.50), "gaze/plain": ("DR(eye)VE", 1.00, 0.60),
        "gaze/ib": ("Intention-Branched DR(eye)VE", 0.90, 0.65)}
AGENT_MAE = {"raw": 0.020, "dual": 0.015, "dual_raw": 0.019}


def _runs(logs: Path) -> None:
    for run, (name, kld, cc) in GAZE.items():
        write_table1_row(logs / run, {"model": name, "kld": kld, "cc": cc, "kld_driving": kld - 0.1,
                                      "cc_driving": cc + 0.05})
    for agent, mae in AGENT_MAE.items():
        for seed in (1, 2):
            run = logs / f"agents/{agent}/seed{seed}"
            value = mae + 0.001 * seed
            write_table2_row(run, {"agent": agent, "seed": seed, "step": 20, "mse": 2 * value, "mae": value})
            # step 20 logged twice (a resumed run): the last value wins
            (run / CURVE_FILE).write_text(f"step,mse,mae\n10,0.1,0.05\n20,9,9\n20,{2 * value},{value}\n")


def _examples_callback_output(folder: Path) -> None:
    cb = SaliencyTestExamples(num_examples=2, every=1)
    trainer = SimpleNamespace(is_global_zero=True, log_dir=str(folder))
    cb.on_test_epoch_start(trainer, None)
    for i in range(3):
        batch = {"rgb_last": torch.full((2, 3, 8, 8), 0.5), "target": torch.rand(2, 8, 8),
                 "driving": torch.tensor([False, True])}
        cb.on_test_batch_end(trainer, None, {"full": torch.rand(2, 8, 8) + i}, batch, i)
    cb.on_test_end(trainer, None)


def test_examples_callback_keeps_driving_frames_first(tmp_path):
    _examples_callback_output(tmp_path)
    with h5py.File(tmp_path / EXAMPLES_FILE) as f:
        assert f["frames"].shape == (2, 8, 8, 3) and f["frames"].dtype == np.uint8
        assert int(f["frames"][0, 0, 0, 0]) == 128  # 0.5 * 255 rounded
        assert f["predicted"].shape == f["ground_truth"].shape == (2, 8, 8)
        assert f["predicted"][1].min() >= 1.0  # the second kept batch (i = 1)


def _pipeline_outputs(tmp_path: Path) -> tuple[Path, Path]:
    """(logs, CoRL2017 root) as a pipeline leaves them for the report: runs, sidecars, mean map, examples."""
    logs, cil = tmp_path / "logs", tmp_path / "corl"
    _runs(logs)
    write_cil_root(cil, train_files=1, val_files=2, rows=20)
    write_attention(cil, "SeqVal")
    write_mean_map(cil)
    _examples_callback_output(logs / "gaze/ib")
    return logs, cil


def test_report_writes_tables_figures_and_checks_the_claims(tmp_path):
    logs, cil = _pipeline_outputs(tmp_path)
    path = report_module.report(gaze_runs=list(GAZE), agents=["raw", "dual", "dual_raw"], seeds=[1, 2], logs=logs,
                                out=tmp_path / "out", examples_run="gaze/ib", cil_root=cil, mask_frame=25)
    text = path.read_text()
    for name in ("fig4_masks.png", "fig5_predictions.png", "fig7_test_mae.png", "table1.md", "table2.csv"):
        assert (tmp_path / "out" / name).stat().st_size > 0
        assert name in text or name.endswith((".md", ".csv"))
    # raw MAE mean 0.0215, dual 0.0165: -23.3 %; the claims are checked against these numbers
    assert "dual vs raw test MAE: 0.0165 vs 0.0215 (-23.3%" in text
    assert ("Intention-branched vs plain DR(eye)VE (all frames): KLD 0.900 vs 1.000, CC 0.650 vs 0.600: "
            "the paper's ordering holds") in text
    assert ("Intention-branched vs the mean fixation map (driving frames): KLD 0.800 vs 1.200, CC 0.700 vs 0.550: "
            "beating the mean map holds") in text
    assert report_module.read_curve(logs / "agents/raw/seed1", "mae") == [(10, 0.05), (20, 0.021)]
    blind = next(r for r in blind_rows(cil) if r["agent"] == "blind_mean" and r["town"] == "all")
    assert f"dual: test MAE 0.0165, {0.0165 / blind['mae']:.2f}x the image-blind predictor's ({blind['mae']:.4f}" in text
    assert "| blind_mean | 1 |" in text and "| blind_speed | 1 |" in text  # Table II's floor
    # dual 0.0165 +- 0.0007 vs its capacity control 0.0205: the gain over raw survives the control
    assert ("Capacity control: dual 0.0165 vs dual_raw (the same net, raw frames on both stacks) 0.0205 vs raw "
            "0.0215: the dual agent's gain over raw survives the control") in text


def _drive_lines() -> list[dict]:
    from test_table3 import line

    lines = [line("expert", None, "one_turn", "training", True, 100.0, 150.0),
             line("blind", None, "one_turn", "training", False, 20.0, 30.0)]
    for seed, (a, b) in ((1, (True, True)), (2, (True, False))):  # raw: 100% and 50% -> 75 +- 35
        lines += [line("raw", seed, "straight", "training", a, 100.0, 100.0),
                  line("raw", seed, "one_turn", "training", b, 100.0 if b else 40.0, 80.0)]
    for seed in (1, 2):  # dual: 0% and 50% -> 25 +- 35: 50 points worse than raw, beyond the spread
        lines += [line("dual", seed, "straight", "training", seed == 2, 100.0 if seed == 2 else 30.0, 60.0),
                  line("dual", seed, "one_turn", "training", False, 10.0, 10.0)]
    lines[0]["turns"], lines[0]["turns_completed"] = 1, 1
    lines[1]["turns"], lines[1]["turns_completed"] = 1, 0
    return lines


def test_report_adds_table3_its_figure_and_the_closed_loop_claims(tmp_path):
    logs, cil = _pipeline_outputs(tmp_path)
    drive = logs / "drive"
    (drive / "videos").mkdir(parents=True)
    (drive / "episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in _drive_lines()))
    (drive / "videos" / "expert.mp4").write_bytes(b"mp4")
    out = tmp_path / "out"
    text = report_module.report(gaze_runs=list(GAZE), agents=["raw", "dual"], seeds=[1, 2], logs=logs, out=out,
                                examples_run="gaze/ib", cil_root=cil, mask_frame=25, drive_run="drive").read_text()
    assert "## Table III: closed-loop driving" in text and (out / "table3.md").read_text() in text
    assert (out / "table3.csv").is_file() and (out / "fig_driving.png").stat().st_size > 0
    assert "](../logs/drive/videos/expert.mp4)" in text  # linked from the report's folder
    assert "expert drives: success 100% ± 0 over 1 seed(s), 1 episodes; route completion 100%; " in text
    assert "blind drives: success 0% ± 0 over 1 seed(s), 1 episodes" in text and "turns completed 0 of 1." in text
    assert "raw drives: success 75% ± 35 over 2 seed(s), 4 episodes; route completion 85%; driving score 0.85." in text
    assert "The bounds: the expert succeeds in 100% of its episodes, the image-blind agent in 0%" in text
    assert "dual vs raw in closed loop: success 25% vs 75% (-50 points, spread 35): worse than raw." in text
    # offline dual is best (MAE 0.0165 vs 0.0215), closed loop raw: the offline best is not the best driver
    assert ("Offline order (test MAE, best first): dual, raw; closed-loop order (success, then driving score): "
            "raw, dual.") in text
    assert "The offline best is not the best driver" in text


def test_report_names_a_missing_run(tmp_path):
    with pytest.raises(DataError, match="gaze/none"):
        report_module.report(gaze_runs=["gaze/none"], agents=["raw"], seeds=[1], logs=tmp_path)


def test_overlay_blends_the_jet_colours_of_the_map_scaled_by_its_maximum():
    image = np.full((4, 6, 3), 100, np.uint8)
    att = np.zeros((4, 6), np.float32)
    att[0, 0] = 2.0
    out = overlay(image, att, alpha=0.5)
    assert out.shape == image.shape and out.dtype == np.uint8
    # jet at 0 is dark blue (0, 0, 0.5), at the maximum dark red (0.5, 0, 0): half frame, half colour
    np.testing.assert_allclose(out[3, 5], [50, 50, 50 + 63.75], atol=1)
    np.testing.assert_allclose(out[0, 0], [50 + 63.75, 50, 50], atol=1)
