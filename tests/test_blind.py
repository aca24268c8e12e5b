"""Image-blind Table II references: per-command training means, the speed copy, scores per town, hand-computed."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from driving_helpers import frame_targets, image_for, write_cil_root

from gazeattn.data.cil_hdf5 import file_towns, index_split
from gazeattn.data.command_means import command_means
from gazeattn.errors import DataError
from gazeattn.metrics.control import CODEVILLA_WEIGHTS, TASKS
from gazeattn.reports.blind import blind_rows, blind_validation_errors, predict, towns_in_order

FOLLOW, LEFT, RIGHT, STRAIGHT, NONE = 2.0, 3.0, 4.0, 5.0, 0.0  # CoRL2017 command codes
NAN = float("nan")
# steer, gas, brake, speed km/h (/ 3.6 / 25: 36 -> 0.4, 27 -> 0.3, 18 -> 0.2, 9 -> 0.1), command code
TRAIN = [(0.2, 0.5, 0.0, 36.0, FOLLOW), (0.4, 0.7, 0.0, 18.0, FOLLOW), (-0.6, 0.0, 1.0, 0.0, LEFT),
         (0.4, 0.4, 0.0, 18.0, RIGHT), (NAN, 0.9, 0.0, 9.0, LEFT)]  # the last row is invalid: skipped
TEST_TOWN01 = [(0.5, 0.6, 0.0, 27.0, FOLLOW), (-0.4, 0.0, 1.0, 9.0, LEFT)]
TEST_TOWN02 = [(0.1, 0.6, 0.0, 18.0, STRAIGHT), (0.4, 0.4, 0.0, 36.0, RIGHT)]
pytestmark = pytest.mark.filterwarnings("ignore:.*frames with NaN targets skipped")
ROW_FIELDS = ("agent", "seed", "step", "mse", "mae", *(f"{k}_{t}" for k in ("mse", "mae") for t in TASKS))  # Table II


def _write(path: Path, rows: list[tuple[float, ...]], town: str | None = None) -> None:
    """One CoRL2017 file whose steer, gas, brake, speed and command columns are `rows`."""
    rng = np.random.default_rng(0)
    targets = frame_targets(len(rows), np.zeros(len(rows), int), rng)
    targets[:, [0, 1, 2, 10, 24]] = np.array(rows, np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f["rgb"] = image_for(np.nan_to_num(targets[:, 0]), rng)
        f["targets"] = targets
        if town is not None:
            f.attrs["town"] = town


@pytest.fixture
def root(tmp_path: Path) -> Path:
    _write(tmp_path / "SeqTrain" / "data_00000.h5", TRAIN)
    _write(tmp_path / "SeqVal" / "data_00000.h5", TEST_TOWN01)
    _write(tmp_path / "SeqVal" / "data_00001.h5", TEST_TOWN02)
    return tmp_path


def _row(rows, agent, town):
    (row,) = [r for r in rows if r["agent"] == agent and r["town"] == town]
    return row


def test_means_per_command_skip_invalid_rows_and_fall_back_to_the_overall_mean(root):
    with pytest.warns(UserWarning, match="1 frames with NaN targets skipped"):
        means = command_means(index_split(root / "SeqTrain"))
    np.testing.assert_allclose(means, [[0.3, 0.6, 0.0, 0.3],     # follow
                                       [-0.6, 0.0, 1.0, 0.0],    # left (the NaN-steer left row left out)
                                       [0.4, 0.4, 0.0, 0.2],     # right
                                       [0.1, 0.4, 0.25, 0.2],    # straight: never seen, all 4 valid rows
                                       [0.1, 0.4, 0.25, 0.2]], atol=1e-6)  # none: the same
    preds = predict(means, np.array([1, 3]), np.array([0.7, 0.8], np.float32))
    np.testing.assert_allclose(preds, [[-0.6, 0.0, 1.0, 0.7], [0.1, 0.4, 0.25, 0.8]], atol=1e-6)


def test_scores_of_both_predictors_on_the_split_and_per_town(root):
    towns = towns_in_order([("Town01", 1), ("Town02", 1)])
    assert towns == {"data_00000.h5": "Town01", "data_00001.h5": "Town02"}
    rows = blind_rows(root, towns=towns)
    assert [(r["agent"], r["town"], r["frames"]) for r in rows] == [
        ("blind_mean", "all", 4), ("blind_mean", "Town01", 2), ("blind_mean", "Town02", 2),
        ("blind_speed", "all", 4), ("blind_speed", "Town01", 2), ("blind_speed", "Town02", 2)]
    assert all(set(ROW_FIELDS) <= set(r) and r["seed"] == "" and r["step"] == 0 for r in rows)
    # errors (steer, gas, brake, speed): Town01 (0.2, 0, 0, 0), (0.2, 0, 0, 0.1); Town02 (0, 0.2, 0.25, 0), (0, 0, 0, 0.2)
    blind = _row(rows, "blind_mean", "all")
    expected_mae = dict(zip(TASKS, (0.1, 0.05, 0.0625, 0.075), strict=True))
    expected_mse = dict(zip(TASKS, (0.02, 0.01, 0.015625, 0.0125), strict=True))
    for task in TASKS:
        assert blind[f"mae_{task}"] == pytest.approx(expected_mae[task], abs=1e-6)
        assert blind[f"mse_{task}"] == pytest.approx(expected_mse[task], abs=1e-6)
    # 0.475 steer + 0.4275 gas + 0.0475 brake + 0.05 speed
    assert blind["mae"] == pytest.approx(0.07559375, abs=1e-6)
    assert blind["mse"] == pytest.approx(0.0151421875, abs=1e-6)
    town01, town02 = _row(rows, "blind_mean", "Town01"), _row(rows, "blind_mean", "Town02")
    assert town01["mae"] == pytest.approx(0.0975, abs=1e-6) and town01["mse"] == pytest.approx(0.01925, abs=1e-6)
    assert town02["mae"] == pytest.approx(0.0536875, abs=1e-6) and town02["mse"] == pytest.approx(0.011034375, abs=1e-6)
    # per command (one test frame each): follow 0.475 * 0.2; left + 0.05 * 0.1; straight 0.4275 * 0.2 + 0.0475 * 0.25
    per_command = {"follow": (0.095, 0.019), "left": (0.1, 0.0195), "right": (0.01, 0.002),
                   "straight": (0.097375, 0.02006875)}
    for command, (mae, mse) in per_command.items():
        assert blind[f"mae_{command}"] == pytest.approx(mae, abs=1e-6), command
        assert blind[f"mse_{command}"] == pytest.approx(mse, abs=1e-6), command
    assert town01["mae_left"] == pytest.approx(0.1, abs=1e-6) and np.isnan(town01["mae_straight"])  # not in Town01
    speed = _row(rows, "blind_speed", "all")
    assert speed["mae_speed"] == 0.0 and speed["mse_speed"] == 0.0
    assert speed["mae"] == pytest.approx(0.07559375 - 0.05 * 0.075, abs=1e-6)
    assert speed["mse"] == pytest.approx(0.0151421875 - 0.05 * 0.0125, abs=1e-6)
    assert speed["mae_steer"] == blind["mae_steer"]


def test_towns_from_the_hdf5_attribute_or_none(root, tmp_path):
    files = sorted((root / "SeqVal").glob("data_*.h5"))
    assert file_towns(files) == [None, None]
    assert {r["town"] for r in blind_rows(root)} == {"all"}  # real CoRL2017 files: the whole split only
    _write(files[0], TEST_TOWN01, town="Town01")
    _write(files[1], TEST_TOWN02, town="Town02")
    assert file_towns(files) == ["Town01", "Town02"]
    assert _row(blind_rows(root), "blind_mean", "Town02")["mae"] == pytest.approx(0.0536875, abs=1e-6)
    assert file_towns(files, {"data_0000[0]*": "A", "*.h5": "B"}) == ["A", "B"]  # the first pattern wins
    with pytest.raises(DataError, match="data_00001.h5: matches none of the town patterns"):
        file_towns(files, {"data_00000.h5": "Town01"})


def test_a_tiny_split_of_the_driving_helpers_scores_a_finite_floor(tmp_path):
    root = write_cil_root(tmp_path, train_files=3, val_files=2)
    rows = blind_rows(root)
    assert [r["agent"] for r in rows] == ["blind_mean", "blind_speed"] and rows[0]["frames"] == 40
    # uniform steer in [-1, 1] around a near-0 mean: MAE ~ 0.5, MSE ~ 1/3
    assert 0.4 < rows[0]["mae_steer"] < 0.6 and 0.25 < rows[0]["mse_steer"] < 0.42
    assert rows[1]["mae"] < rows[0]["mae"]


def test_held_out_training_files_are_left_out_of_the_means_and_score_the_validation_floor(root):
    """hold_out K: the blind means are fit without SeqTrain's last K files (the agents' carved validation set),
    and the validation floor is blind_mean scored on those files: here the follow mean of TRAIN's valid follow
    rows (0.3, 0.6, 0.0, 0.3) against the held-out file's two rows, hand-computed."""
    _write(root / "SeqTrain" / "data_00001.h5", [(0.5, 0.6, 0.0, 27.0, FOLLOW), (0.1, 0.6, 0.0, 18.0, FOLLOW)])
    plain = blind_rows(root, hold_out=1)
    (root / "SeqTrain" / "data_00001.h5").rename(root / "held.h5")
    alone = blind_rows(root)
    assert [r["mae"] for r in plain] == [r["mae"] for r in alone]  # the held-out file is not in the means
    (root / "held.h5").rename(root / "SeqTrain" / "data_00001.h5")
    floor = blind_validation_errors(root, hold_out=1)
    # per task |error| means over the two rows: steer (0.2 + 0.2) / 2, gas 0, brake 0, speed (0 + 0.1) / 2
    per_task = [0.2, 0.0, 0.0, 0.05]
    assert [floor[f"mae_{t}"] for t in TASKS] == pytest.approx(per_task, abs=1e-6)
    assert floor["mae"] == pytest.approx(float(np.dot(CODEVILLA_WEIGHTS, per_task)), abs=1e-6)
    # without held-out files the floor is Table II's: blind_mean on the test split, fit on the whole SeqTrain
    assert blind_validation_errors(root)["mae"] == pytest.approx(_row(blind_rows(root), "blind_mean", "all")["mae"])
