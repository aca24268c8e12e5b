"""The tables' comparison cells on hand-made runs whose answers are known: a clear win, a clear loss, a tie.

Table II: each agent against raw, two-level over seeds and test frames (test_frames.npz), the fallback to the
rows' per-seed scalars, the capacity control. Table I: the intention-branched model against each model, paired
by frame, and driving against traffic frames. The learning speed on hand-made validation curves."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from gazeattn.reports import learning, table1
from gazeattn.reports.table2 import collect, comparisons, table2
from gazeattn.runs import (
    TEST_FRAMES,
    write_table1_row,
    write_table2_row,
    write_test_frames,
    write_test_scores,
)
from gazeattn.stats import TOO_FEW

FRAMES = 50
NOISE = np.tile([-0.002, 0.002], FRAMES // 2)  # each seed's frames: its MAE +- 0.002, mean exactly its MAE
# per agent its three seeds' MAE: dual 25% below raw (a clear win); hard within 1% of raw (a tie: close);
# soft spread widely around raw (undecided); baseline and dual_raw on the wrong side of their claims (losses)
AGENTS = {
    "raw": (0.0200, 0.0210, 0.0190),
    "baseline": (0.0100, 0.0110, 0.0090),
    "hard": (0.0201, 0.0203, 0.0199),
    "soft": (0.0150, 0.0250, 0.0190),
    "dual": (0.0150, 0.0160, 0.0140),
    "dual_raw": (0.0300, 0.0310, 0.0290),
}


def _agent_runs(logs: Path, agents: dict = AGENTS, frames: bool = True) -> None:
    for agent, maes in agents.items():
        for seed, mae in enumerate(maes, 1):
            run = logs / agent / f"seed{seed}"
            write_table2_row(run, {"agent": agent, "seed": seed, "step": 10, "mse": 2 * mae, "mae": mae})
            if frames:
                write_test_frames(run, {"ae": mae + NOISE, "se": 2 * mae + NOISE, "command": np.zeros(FRAMES),
                                        "town": np.full(FRAMES, -1)}, [])


def _row(text: str, agent: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(f"| {agent} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_table2_compares_each_agent_with_raw_over_seeds_and_frames(tmp_path):
    _agent_runs(tmp_path / "runs")
    versus = comparisons(collect([tmp_path / "runs"]))
    dual = versus["dual"]["mae"].comparison
    assert (dual.level, dual.n_a, dual.n_b, dual.paired_seeds) == ("seed means", 3, 3, True)  # the same seeds
    assert dual.rel_diff == pytest.approx(-0.25) and dual.prob_improvement == 1.0  # every dual seed below every raw's
    # seed k of dual is 0.75 x seed k of raw: paired, the ratio barely moves ([-28.0%, -21.8%] on the log scale)
    assert -0.35 < dual.rel_low < dual.rel_high < -0.14 and dual.verdict == "supported"
    hard = versus["hard"]["mae"].comparison
    # hard - raw by seed: +0.0001, -0.0007, +0.0009 (sd 0.0008): ± t(0.975, 2) 0.0008 / sqrt(3) is about ±10% of raw,
    # so 3 seeds cannot show it within ±10% (the percentile bootstrap said supported: it covers 78% at 3 seeds)
    assert hard.claim == "close" and hard.verdict == "undecided at this size"
    assert hard.prob_improvement == pytest.approx(4 / 9)
    assert hard.rel_low < -0.08 and 0.1 < hard.rel_high < 0.12 and hard.to_decide().startswith("about 4 seeds")
    soft = versus["soft"]["mae"].comparison  # its seeds range from -25% to +25% of raw's: no gain, or 10%?
    assert soft.claim == "no_gain" and soft.rel_low < -0.1 < soft.rel_high and soft.verdict == "undecided at this size"
    assert soft.to_decide().startswith("about ") and "seeds per group (now 3)" in soft.to_decide()
    base = versus["baseline"]["mae"].comparison  # the paper: far above raw; here half of raw's
    assert base.claim == "above" and base.verdict == "contradicted" and base.prob_improvement == 1.0
    assert versus["dual_raw"]["mae"].comparison.verdict == "contradicted"  # 50% above raw, judged "below"
    control = versus["dual vs dual_raw"]["mae"].comparison
    assert control.verdict == "supported" and control.rel_diff == pytest.approx(0.015 / 0.03 - 1)

    text = table2([tmp_path / "runs"], out=tmp_path / "t2.md")
    head = _row(text, "Agent")
    assert head[:8] == ["Agent", "seeds", "Multi-Task MSE (↓)", "Multi-Task MAE (↓)", "MSE vs raw", "MAE vs raw",
                        "P(MAE < raw)", "MAE verdict"]
    cells = dict(zip(head, _row(text, "dual"), strict=True))
    assert cells["MAE vs raw"] == dual.cell() + " paired" and cells["MAE vs raw"].startswith("-25.0% [")
    assert (cells["P(MAE < raw)"], cells["MAE verdict"]) == ("1.00", "below raw: supported")
    assert dict(zip(head, _row(text, "hard"), strict=True))["MAE verdict"] == (
        "within ±10% of raw (equivalence): undecided at this size")
    assert dict(zip(head, _row(text, "soft"), strict=True))["MAE verdict"] == (
        "no gain larger than 10% over raw (non-superiority): undecided at this size")
    assert dict(zip(head, _row(text, "baseline"), strict=True))["MAE verdict"] == "above raw: contradicted"
    assert _row(text, "raw")[4:8] == ["—"] * 4
    assert "| dual vs dual_raw | 3 vs 3 | " in text and "below dual_raw: supported |" in text
    assert "†" not in text and "the t interval over seeds of each seed's mean test error" in text
    assert "computed as rliable defines it (re-implemented in gazeattn.stats.improvement" in text
    with open(tmp_path / "t2.csv", newline="") as f:
        rows = {r["agent"]: r for r in csv.DictReader(f)}
    assert float(rows["dual"]["mae_vs_raw"]) == pytest.approx(-0.25) and rows["dual"]["mae_verdict_vs_raw"] == "supported"
    assert rows["hard"]["mae_claim_vs_raw"] == "close" and rows["raw"]["mae_verdict_vs_raw"] == ""
    assert float(rows["dual"]["mae_mean"]) == pytest.approx(0.015)  # the old columns as they were


def test_table2_falls_back_to_per_seed_scalars_and_says_so(tmp_path):
    _agent_runs(tmp_path / "runs", {a: AGENTS[a] for a in ("raw", "dual")})
    (tmp_path / "runs" / "raw" / "seed2" / TEST_FRAMES).unlink()  # an old run: tested before the file existed
    versus = comparisons(collect([tmp_path / "runs"]))
    dual = versus["dual"]["mae"].comparison
    assert dual.level == "seeds" and dual.verdict == "supported"
    # per-seed scalars alone, paired by seed: inside the range of the seeds' ratios, [0.014 / 0.021 - 1, 0.016 / 0.019 - 1]
    assert 0.014 / 0.021 - 1 <= dual.rel_low < dual.rel_high <= 0.016 / 0.019 - 1
    text = table2([tmp_path / "runs"], out=tmp_path / "t2.md")
    assert _row(text, "dual")[5] == dual.cell() + " † paired" and "† per-seed scalars only" in text


def test_table2_with_one_seed_each_resamples_frames_and_with_one_side_has_no_interval(tmp_path):
    _agent_runs(tmp_path / "one", {"raw": (0.02,), "dual": (0.015,)})
    one = comparisons(collect([tmp_path / "one"]))["dual"]["mae"]
    # one seed a side: the frames' interval is shown, but it holds no seeds' spread: no verdict
    assert one.comparison.level == "items" and one.poi() == "1.00 (frames)" and one.comparison.verdict == "too few seeds"
    assert one.cell().endswith("(frames only)") and one.verdict() == "below raw: too few seeds"
    _agent_runs(tmp_path / "mixed", {"raw": (0.02,), "dual": (0.015, 0.016)})
    mixed = comparisons(collect([tmp_path / "mixed"]))["dual"]["mae"]
    assert mixed.comparison is None and mixed.cell() == "-22.5% (no interval: 1 seed of raw)"
    assert mixed.verdict() == "below raw: n/a"


N = 40
DRIVING = np.arange(N) < 20
WIGGLE = 0.05 * np.sin(np.arange(N))
IB_KLD, IB_CC = np.where(DRIVING, 0.5, 1.0) + WIGGLE, np.where(DRIVING, 0.8, 0.6) + 0.4 * WIGGLE
# per model (kld, cc) per frame: one clearly worse than IB, one the same (a tie), one clearly better, one worse
# but with unnamed frames (unpaired), and one without per-frame scores at all
MODELS = {
    "Intention-Branched DR(eye)VE": (IB_KLD, IB_CC, True),
    "Mean fixation map": (IB_KLD + 0.3, IB_CC - 0.1, True),
    "DR(eye)VE": (IB_KLD, IB_CC, True),
    "DeepGaze II": (np.where(DRIVING, 0.4, 0.2) + WIGGLE, np.where(DRIVING, 0.85, 0.9) + 0.4 * WIGGLE, True),
    "MLNet": (IB_KLD + 0.3, IB_CC - 0.1, False),
}


SEED_SHIFT = (0.0, 0.012, -0.009, 0.004)  # per seed, times the model's number + 1: seeds that differ by model


def _gaze_runs(logs: Path, seeds: int = 1) -> list[Path]:
    """Each model's runs (one folder a seed when several) and RMDN's row without frames."""
    runs = []
    for k, (name, (kld, cc, named)) in enumerate(MODELS.items()):
        for s in range(seeds):
            run = logs / f"gaze{k}" / f"seed{s + 1}" if seeds > 1 else logs / f"gaze{k}"
            shift = SEED_SHIFT[s] * (k + 1)
            kld_s, cc_s = kld + shift, cc - shift
            write_table1_row(run, {"model": name, "kld": kld_s.mean(), "cc": cc_s.mean(),
                                   "kld_driving": kld_s[DRIVING].mean(), "cc_driving": cc_s[DRIVING].mean()})
            ids = {"episode": np.zeros(N), "frame": np.arange(N)} if named else {}
            write_test_scores(run, {"kld": kld_s, "cc": cc_s, "driving": DRIVING, "command": np.zeros(N), **ids},
                              ["ep"] if named else [])
            runs.append(run)
    write_table1_row(logs / "rmdn", {"model": "RMDN", "kld": 1.0, "cc": 0.6, "kld_driving": 0.9, "cc_driving": 0.6})
    return [*runs, logs / "rmdn"]


def test_table1_of_one_run_a_model_gives_the_frames_interval_and_withholds_the_verdict(tmp_path):
    """One run a model: the interval resamples its test frames (paired where both named the same frames), and
    every verdict is withheld ("one run": the seeds' spread is not measured)."""
    table = table1.build(_gaze_runs(tmp_path))
    against = {name: (cells, frames, paired) for name, cells, frames, paired in table.against}
    assert list(against) == ["Mean fixation map", "DR(eye)VE", "DeepGaze II", "MLNet"]  # RMDN: no frames
    worse, frames, paired = against["Mean fixation map"]
    assert (frames, paired) == (N, True)
    # 0.3 lower KLD and 0.1 higher CC on every frame: the paired interval has no width
    assert table1.cell(worse["kld"]) == "-0.300 [-0.300, -0.300]" and worse["kld"].level == "items"
    assert worse["cc_driving"].diff == pytest.approx(0.1) and worse["kld"].n_a == N
    assert worse["kld"].prob_improvement == 1.0
    tie = against["DR(eye)VE"][0]
    assert all(c.low == c.high == 0.0 for c in tie.values())
    unpaired = against["MLNet"]
    assert unpaired[2] is False and unpaired[0]["kld"].high - unpaired[0]["kld"].low > 0.1  # the frames' spread
    every = [c for cells, _, _ in against.values() for c in cells.values()]
    every += [c for _, cells, _, _ in table.driving for c in cells.values()]
    assert every and all(c.verdict == TOO_FEW for c in every)

    driving = {name: (cells, n_d, n_t) for name, cells, n_d, n_t in table.driving}
    ib = driving["Intention-Branched DR(eye)VE"]
    assert (ib[1], ib[2]) == (20, 20)
    assert ib[0]["kld"].diff == pytest.approx(-0.5 + WIGGLE[DRIVING].mean() - WIGGLE[~DRIVING].mean())

    text = table1.table1([str(r) for r in _gaze_runs(tmp_path / "again")], out=str(tmp_path / "t1.md"))
    assert "| Mean fixation map | 40 | -0.300 [-0.300, -0.300] one run | +0.100 [+0.100, +0.100] one run |" in text
    assert "| MLNet | 40 (unpaired) | " in text
    assert "| Intention-Branched DR(eye)VE | 20 | 20 | -0.502 [" in text
    assert "(\"one run\")" in text and "No test_scores.npz" in text and "RMDN" in text.split("No test_scores")[1]
    assert (tmp_path / "t1.md").read_text().startswith("Table I: gaze prediction on the test episodes\n\n| Network |")


def test_table1_of_seeds_judges_over_seeds_and_frames(tmp_path):
    """Three runs a model are its seeds: the interval is over seeds and frames (the crossed design where both
    scored the same frames, a t interval over seed means where not), and the verdicts are given."""
    table = table1.build(_gaze_runs(tmp_path, seeds=3))
    against = {name: (cells, frames, paired) for name, cells, frames, paired in table.against}
    assert list(against) == ["Mean fixation map", "DR(eye)VE", "DeepGaze II", "MLNet"]
    worse, frames, paired = against["Mean fixation map"]
    assert (frames, paired) == (N, True) and worse["kld"].level == "crossed" and worse["kld"].unit == "seeds"
    # the seeds' means differ by model (SEED_SHIFT x (k + 1)): a difference of -0.3 - mean shift, with width
    shifts = np.array(SEED_SHIFT[:3])
    assert worse["kld"].diff == pytest.approx(float(shifts.mean() * (1 - 2)) - 0.3)
    assert worse["kld"].low < worse["kld"].diff < worse["kld"].high < 0
    assert worse["kld"].verdict == "supported" and worse["cc_driving"].verdict == "supported"
    assert all(c.verdict == "undecided at this size" for c in against["DR(eye)VE"][0].values())  # seeds only
    better = against["DeepGaze II"][0]  # 0.1 better on driving frames: within the seeds' spread of up to 0.07
    assert better["kld"].verdict == better["cc"].verdict == "contradicted"
    assert better["kld_driving"].verdict == better["cc_driving"].verdict == "undecided at this size"
    unpaired = against["MLNet"]
    assert unpaired[2] is False and unpaired[0]["kld"].level == "seed means"
    assert unpaired[0]["kld"].verdict == "supported"
    driving = {name: cells for name, cells, _, _ in table.driving}
    ib = driving["Intention-Branched DR(eye)VE"]
    assert ib["kld"].verdict == "supported" and ib["cc"].verdict == "supported" and ib["kld"].paired_seeds
    # each seed's shift moves both subsets alike: driving - traffic is the same for every seed, the interval none
    assert ib["kld"].low == pytest.approx(ib["kld"].high)
    assert all(c.verdict == "contradicted" for c in driving["DeepGaze II"].values())  # driving is harder there


def _curve(final: float, reach: float) -> list[tuple[int, float]]:
    """Validations at 0..400: from 1.0 down to `reach` at step 100, then linearly to `final` at 400."""
    return [(0, 1.0), (100, reach), (200, reach + (final - reach) / 3), (300, reach + 2 * (final - reach) / 3),
            (400, final)]


def test_learning_speed_on_hand_made_curves():
    curves = {
        "raw": [_curve(0.30, 0.6), _curve(0.31, 0.61), _curve(0.29, 0.59)],  # final mean 0.30
        "dual": [_curve(0.15, 0.3), _curve(0.16, 0.31), _curve(0.14, 0.29)],  # at raw's final by step ~100
        "hard": [_curve(0.50, 0.8)] * 3,  # never reaches 0.30
        "blind_mean": [_curve(0.9, 1.0)] * 3,  # the floor is no agent
    }
    speed = learning.build(curves, blind_mae=1.2)
    assert speed.thresholds == pytest.approx({"raw_final": 0.30, "floor": 0.6})
    assert list(speed.rows) == ["raw", "dual", "hard"]
    raw, dual, hard = (speed.rows[a] for a in ("raw", "dual", "hard"))
    assert raw["floor"].value == pytest.approx(100.0, abs=5)  # raw is at 0.6 about step 100
    assert 100.0 < dual["raw_final"].value < 110.0 and math.isinf(hard["raw_final"].value)
    assert hard["raw_final"] == learning.Estimate(math.inf, math.inf, math.inf)
    # the dual curve lies below raw's everywhere after step 0: a lower area, sooner at raw's final MAE
    assert speed.versus["raw"]["area"].verdict == "supported" and speed.versus["raw"]["raw_final"].verdict == "supported"
    assert speed.versus["hard"]["raw_final"].verdict == "supported"  # hard's bound (400) only flatters hard
    assert speed.verdict() == "supported"
    text = learning.markdown(speed)
    assert "steps to raw's final MAE (0.3000)" in text and "steps to 0.5x the image-blind floor (0.6000)" in text
    assert "| hard | 3 | never | " in text
    assert "against every other agent: supported." in text

    one = learning.build({"raw": curves["raw"][:1], "dual": curves["dual"][:1]}, blind_mae=1.2)
    assert one.versus["raw"]["area"] is None and one.verdict() is None
    assert "(1 seed)" in learning.markdown(one) and "n/a (fewer than 2 seeds)" in learning.markdown(one)
    slow = learning.build({**curves, "dual": curves["hard"]}, blind_mae=1.2)
    assert slow.verdict() == "contradicted"  # dual above raw's curve: a larger area, never at raw's final MAE
