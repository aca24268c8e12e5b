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
from gazeattn.runs import write_table1_row, write_table2_row, write_test_frames, write_test_scores

GAZE = {"gaze/mean": ("Mean fixation map", 1.30, 0.50), "gaze/plain": ("DR(eye)VE", 1.00, 0.60),
        "gaze/ib": ("Intention-Branched DR(eye)VE", 0.90, 0.65)}
# per agent its mean MAE over seeds 1-3; seed k adds 0.001 (k - 2), the same for every agent (a seed's training
# order shared), and a jitter of the agent's own: dual 25% below raw, hard within 1% (a tie), soft 8% below (inside
# 10%, but its seeds' jitter leaves 3 seeds unable to tell), dual_raw 5% below raw, the dual agent 21% below it
AGENT_MAE = {"raw": 0.020, "hard": 0.0201, "soft": 0.0184, "dual": 0.015, "dual_raw": 0.019}
JITTER = {"raw": (0.0, 0.0, 0.0), "hard": (0.0002, -0.0002, 0.0), "soft": (0.0008, -0.0008, 0.0),
          "dual": (0.0001, 0.0, -0.0001), "dual_raw": (0.0, 0.0001, -0.0001)}
SEEDS = [1, 2, 3]
AGENTS = list(AGENT_MAE)
GAZE_FRAMES = 20  # 10 driving, then 10 traffic frames
WIGGLE = np.tile([-0.02, 0.02], GAZE_FRAMES // 2)  # mean 0 on either half
FRAME_NOISE = np.tile([-0.001, 0.001], 25)  # an agent seed's 50 test frames: mean exactly its MAE


GAZE_RUNS = [f"{run}/seed{seed}" for run in GAZE for seed in SEEDS]  # each gaze model's three seeds
GAZE_SHIFT = {1: -0.004, 2: 0.0, 3: 0.004}  # seed k's offset of every frame's scores, the same for every model


def _gaze_seeds(run: Path, name: str, kld: float, cc: float, driving: np.ndarray) -> list[Path]:
    """A gaze model's seeds (run/seed<k>): driving frames 0.1 easier than the mean, traffic frames 0.1 harder,
    every frame moved by GAZE_SHIFT[k]."""
    folders = [run / f"seed{k}" for k in SEEDS]
    for k, folder in zip(SEEDS, folders, strict=True):
        shift = GAZE_SHIFT[k]
        write_table1_row(folder, {"model": name, "kld": kld + shift, "cc": cc - shift, "kld_driving": kld - 0.1 + shift,
                                  "cc_driving": cc + 0.05 - shift})
        write_test_scores(folder, {"kld": kld + np.where(driving, -0.1, 0.1) + WIGGLE + shift,
                                   "cc": cc + np.where(driving, 0.05, -0.05) + WIGGLE / 4 - shift, "driving": driving,
                                   "command": np.zeros(GAZE_FRAMES), "episode": np.zeros(GAZE_FRAMES),
                                   "frame": np.arange(GAZE_FRAMES)}, ["ep"])
    return folders


def _runs(logs: Path) -> None:
    driving = np.arange(GAZE_FRAMES) < GAZE_FRAMES // 2
    for run, (name, kld, cc) in GAZE.items():
        _gaze_seeds(logs / run, name, kld, cc, driving)
    for agent, mae in AGENT_MAE.items():
        for seed in SEEDS:
            run = logs / f"agents/{agent}/seed{seed}"
            value = mae + 0.001 * (seed - 2) + JITTER[agent][seed - 1]
            write_table2_row(run, {"agent": agent, "seed": seed, "step": 20, "mse": 2 * value, "mae": value})
            write_test_frames(run, {"ae": value + FRAME_NOISE, "se": 2 * value + FRAME_NOISE,
                                    "command": np.zeros(50), "town": np.full(50, -1)}, [])
            (run / "config.yaml").write_text("trainer:\n  precision: bf16-mixed\n")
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


def _verdicts(text: str) -> dict[str, list[str]]:
    """The verdict table's rows by claim: [verdict, evidence, what would decide it]."""
    section = text.split("## The paper's claims: verdicts")[1].split("\n## ")[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines() if line.startswith("| ")]
    return {r[0]: r[1:] for r in rows[1:]}


def test_report_writes_tables_figures_and_checks_the_claims(tmp_path):
    logs, cil = _pipeline_outputs(tmp_path)
    path = report_module.report(gaze_runs=GAZE_RUNS, agents=AGENTS, seeds=SEEDS, logs=logs,
                                out=tmp_path / "out", examples_run="gaze/ib", cil_root=cil, mask_frame=25)
    text = path.read_text()
    for name in ("fig4_masks.png", "fig5_predictions.png", "fig7_test_mae.png", "table1.md", "table2.csv"):
        assert (tmp_path / "out" / name).stat().st_size > 0
        assert name in text or name.endswith((".md", ".csv"))
    verdicts = _verdicts(text)
    assert list(verdicts) == ["IB best in Table I", "driving frames easier than traffic frames",
                              "dual below raw (paper: -25.5% MAE)", "dual learns faster",
                              "hard within ±10% of raw (equivalence)",
                              "soft: no gain larger than 10% over raw (non-superiority)",
                              "dual's gain survives dual_raw"]
    # IB 0.1 below plain DR(eye)VE's KLD and 0.05 above its CC on every frame, further from the mean map: 8 wins
    assert verdicts["IB best in Table I"][0] == "supported" and "8 comparisons: 8 supported" in verdicts[
        "IB best in Table I"][1]
    easier = verdicts["driving frames easier than traffic frames"]
    assert easier[0] == "supported" and "KLD driving − traffic -0.200 [" in easier[1]
    # raw MAE mean 0.020, dual 0.015: -25.0%, every dual seed below every raw seed; the same seeds: paired
    dual = verdicts["dual below raw (paper: -25.5% MAE)"]
    assert dual[0] == "supported" and dual[1].startswith("MAE -25.0% [-26.8%, -23.1%] paired, P(lower) 1.00")
    assert dual[2] == "—" and dual[3].startswith("supported (p 0.00013, Holm 0.00067, family of 7)")
    assert verdicts["dual learns faster"][0] == "supported"
    assert verdicts["hard within ±10% of raw (equivalence)"][0] == "supported"
    # 0.0184 vs 0.020, -8.0%: inside 10%, but soft's own jitter (±0.0008 by seed) leaves the interval past -10%
    soft = verdicts["soft: no gain larger than 10% over raw (non-superiority)"]
    assert soft[0] == "undecided at this size" and soft[1].startswith("MAE -8.0% [-17.0%, +2.0%] paired")
    assert soft[2].startswith("about ") and "seeds per group (now 3) would make it supported" in soft[2]
    assert "claim: no gain larger than 10% over raw (non-superiority)" in soft[1]
    assert verdicts["dual's gain survives dual_raw"][0] == "supported"
    assert "Verdict, family-wise 5% (Holm)" in text
    # nothing reads a claim off a point estimate or the seeds' spread any more
    assert "ordering holds" not in text and "spread" not in text and "survives the control" not in text
    assert f"written on a CPU {report_module.cpu_model()}" in text
    assert ("bf16-mixed for raw seeds 1 2 3, hard seeds 1 2 3, soft seeds 1 2 3, dual seeds 1 2 3, dual_raw seeds "
            "1 2 3.") in text
    assert "Another CPU" in text and "another precision gives other digits" in text
    assert report_module.read_curve(logs / "agents/raw/seed1", "mae") == [(10, 0.05), (20, 0.019)]
    blind = next(r for r in blind_rows(cil) if r["agent"] == "blind_mean" and r["town"] == "all")
    assert f"dual: test MAE 0.0150, {0.0150 / blind['mae']:.2f}x the image-blind predictor's ({blind['mae']:.4f}" in text
    assert f"below 0.5x the floor ({0.5 * blind['mae']:.4f}), supported." in text
    assert "| blind_mean | 1 |" in text and "| blind_speed | 1 |" in text  # Table II's floor
    assert "| dual | 3 | 0.0300 ± 0.0018 | 0.0150 ± 0.0009 | -25.0% [-26.8%, -23.1%] paired |" in text  # Table II's
    assert "| dual vs dual_raw | 3 vs 3 |" in text
    assert "## Learning speed" in text and "steps to raw's final MAE (0.0200)" in text
    assert "band: the seeds' range, min to max" in text


def _flat_seeds(run: Path, name: str, kld: float, cc: float, driving: np.ndarray) -> list[Path]:
    """A gaze model's three seeds with the same scores on driving and traffic frames, moved by GAZE_SHIFT."""
    for k in SEEDS:
        shift = GAZE_SHIFT[k]
        write_table1_row(run / f"seed{k}", {"model": name, "kld": kld + shift, "cc": cc, "kld_driving": kld + shift,
                                            "cc_driving": cc})
        write_test_scores(run / f"seed{k}", {"kld": kld + WIGGLE + shift, "cc": cc + WIGGLE, "driving": driving,
                                             "command": np.zeros(GAZE_FRAMES), "episode": np.zeros(GAZE_FRAMES),
                                             "frame": np.arange(GAZE_FRAMES)}, ["ep"])
    return [run / f"seed{k}" for k in SEEDS]


def test_verdict_table_on_losses_ties_and_missing_runs(tmp_path):
    """A model better than IB contradicts "IB best"; dual above raw contradicts "dual below raw" (and the learning
    speed: a larger area); hard 50% above raw contradicts "close"; no dual_raw runs: not measured."""
    runs = {}
    driving = np.arange(GAZE_FRAMES) < GAZE_FRAMES // 2
    for name, kld in (("Intention-Branched DR(eye)VE", 1.0), ("DeepGaze II", 0.8), ("DR(eye)VE", 1.0)):
        runs[name] = _flat_seeds(tmp_path / name.split()[0], name, kld, 0.5, driving)
    gaze = report_module.table1.build([r for seeds in runs.values() for r in seeds])
    rows = []
    for agent, mae in (("raw", 0.020), ("dual", 0.030), ("hard", 0.030), ("soft", 0.0202)):
        for seed in (1, 2, 3):
            value = mae + 0.0005 * seed
            rows.append({"agent": agent, "seed": seed, "town": "all", "mae": value, "mse": 2 * value})
    versus = report_module.comparisons(rows)
    curve = {a: [[(0, 1.0), (10, 0.5), (20, r["mae"])] for r in rows if r["agent"] == a] for a in ("raw", "dual")}
    speed = report_module.learning.build(curve, blind_mae=1.0)
    verdicts = {r[0]: r[1:] for r in report_module.verdict_rows(gaze, versus, speed)}
    best = verdicts["IB best in Table I"]
    # against DeepGaze II: 0.2 higher KLD on every frame (contradicted), the same CC; against DR(eye)VE: the same
    assert best[0] == "contradicted" and "8 comparisons: 0 supported, 2 contradicted, 6 undecided" in best[1]
    assert "deciding: D_KL all: against DeepGaze II +0.200 [+0.1" in best[1] and "] (contradicted)" in best[1]
    assert best[2] == "—"
    easier = verdicts["driving frames easier than traffic frames"]  # the same scores on both: a tie, exactly
    assert easier[0] == "undecided at this size" and easier[2].startswith("the estimate sits on the claim's boundary")
    assert verdicts["dual below raw (paper: -25.5% MAE)"][0] == "contradicted"
    assert verdicts["dual learns faster"][0] == "contradicted"
    assert verdicts["hard within ±10% of raw (equivalence)"][0] == "contradicted"
    assert verdicts["soft: no gain larger than 10% over raw (non-superiority)"][0] == "supported"  # +1%: no gain
    assert verdicts["dual's gain survives dual_raw"][:2] == ["not measured here", "no such runs (the same net with "
                                                             "raw frames on both stacks; not in the paper)"]
    assert "| dual learns faster | contradicted |" in report_module.verdict_markdown(report_module.verdict_rows(
        gaze, versus, speed))
    # what could not be compared keeps a claim whose other parts all hold undecided: a model without per-frame
    # scores (IB 0.2 above DeepGaze II otherwise), an agent with one seed's curve (dual below raw's otherwise)
    write_table1_row(tmp_path / "rmdn", {"model": "RMDN", "kld": 0.5, "cc": 0.9, "kld_driving": 0.5, "cc_driving": 0.9})
    partial = report_module.table1.build([*runs["DeepGaze II"], tmp_path / "rmdn"], reference="DeepGaze II")
    curve["hard"] = curve["raw"][:1]
    curve["dual"] = [[(0, 1.0), (10, 0.2), (20, 0.01)]] * 3
    faster = report_module.learning.build(curve, blind_mae=1.0)
    partial_rows = {r[0]: r[1:] for r in report_module.verdict_rows(partial, versus, faster)}
    assert partial_rows["IB best in Table I"][0] == "not measured here"  # DeepGaze II has no other scored model
    assert faster.unmade() == ["hard"] and faster.verdict() == "undecided at this size"
    assert partial_rows["dual learns faster"][0] == "undecided at this size"
    assert partial_rows["dual learns faster"][2] == (
        "the comparisons not made: against hard (fewer than 2 seeds' curves)")
    best_runs = _flat_seeds(tmp_path / "best", "Best", 0.5, 0.9, driving)
    both = report_module.table1.build([*best_runs, *runs["DR(eye)VE"], tmp_path / "rmdn"], reference="Best")
    best = {r[0]: r[1:] for r in report_module.verdict_rows(both, versus, faster)}["IB best in Table I"]
    assert best[0] == "undecided at this size" and best[2] == "the comparisons not made: RMDN (no test_scores.npz)"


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
    text = report_module.report(gaze_runs=GAZE_RUNS, agents=AGENTS, seeds=[1, 2], logs=logs, out=out,
                                examples_run="gaze/ib", cil_root=cil, mask_frame=25, drive_run="drive").read_text()
    assert "## Table III: closed-loop driving" in text and (out / "table3.md").read_text() in text
    assert (out / "table3.csv").is_file() and (out / "fig_driving.png").stat().st_size > 0
    assert "](../logs/drive/videos/expert.mp4)" in text  # linked from the report's folder
    assert "expert drives: success 100% ± 0 over 1 seed(s), 1 episodes; route completion 100%; " in text
    assert "blind drives: success 0% ± 0 over 1 seed(s), 1 episodes" in text and "turns completed 0 of 1." in text
    assert "raw drives: success 75% ± 35 over 2 seed(s), 4 episodes; route completion 85%; driving score 0.85." in text
    assert "The bounds: the expert succeeds in 100% of its episodes, the image-blind agent in 0%" in text
    # dual: 0% and 50% against raw's 100% and 50%, two episodes a seed: -50 points, but 2 seeds x 2 episodes leave the
    # crossed t one degree of freedom (±635 points): too few seeds for a verdict
    assert ("dual vs raw in closed loop: success 25% vs 75% (-50 [-685, +585] points), better than raw: too few "
            "seeds; driving score -0.47 [") in text
    assert "| dual | 2 | 4 | 25 [0, 100] | 0.38 [" in text and "| expert | 1 | 1 | 100 [100, 100] |" in text
    # offline dual is best (MAE 0.0165 vs 0.0215), closed loop raw: the offline best is not the best driver
    assert ("Offline order (test MAE, best first): dual, raw; closed-loop order (success, then driving score): "
            "raw, dual. These are orders of the means, not verdicts") in text
    assert "by the means the offline best is not the best driver" in text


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
