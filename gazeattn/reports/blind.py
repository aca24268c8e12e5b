"""Image-blind reference predictors for Table II: what an agent scores without looking at a frame.

`blind_mean` outputs the mean training target (steer, throttle, brake, speed) of each command; a command the
training split never shows gets the mean of all training targets. `blind_speed` is the same with the speed
output copied from the speed input (the agents are given the speed they predict, so its speed error is 0).
Both are scored on the test split with the agents' metrics (`TaskWeightedMSE` / `TaskWeightedMAE`, the
Codevilla weights), into rows shaped like `AgentTask`'s Table II rows, plus `town` and `frames`.

Per town: real CoRL2017 files carry no town, and neither do the synthetic ones today (`gazeattn synth`
writes the towns of `cil.val` into consecutive file numbers, in the config's order, and stores no
attribute). So the town of a test file comes from a given mapping of file-name patterns to towns
(`towns_in_order` builds it from a synth config's `[(town, files), ...]`), else from the HDF5 attribute
`town` the synthetic world now writes (gazeattn.data.cil_hdf5.file_towns); without either, only the whole
split is scored.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from gazeattn.data.cil_hdf5 import CILIndex, file_towns, index_split
from gazeattn.data.command_means import command_means
from gazeattn.metrics.control import (
    CODEVILLA_WEIGHTS,
    TASKS,
    GroupedControlErrors,
    TaskWeightedMAE,
    TaskWeightedMSE,
    control_results,
)
from gazeattn.runs import ALL_TOWNS, TABLE2_COMMANDS

BLIND_AGENTS = ("blind_mean", "blind_speed")

SPEED = TASKS.index("speed")


def predict(means: np.ndarray, command: np.ndarray, speed: np.ndarray | None = None) -> np.ndarray:
    """(N, 4) predictions: the (5, 4) `means` row of each (N,) command, the speed from `speed` (N,) when given."""
    preds = means[command].copy()
    if speed is not None:
        preds[:, SPEED] = speed
    return preds


def score(preds: np.ndarray, target: np.ndarray, command: np.ndarray,
          weights: Sequence[float] = CODEVILLA_WEIGHTS) -> dict[str, float]:
    """{mse, mae, mse_<task>, mae_<task>, mse_<command>, mae_<command>} of (N, 4) predictions against (N, 4)
    targets, the frames' (N,) commands, as AgentTask computes them (NaN for a command without frames)."""
    p, t = torch.from_numpy(np.ascontiguousarray(preds)), torch.from_numpy(np.ascontiguousarray(target))
    mse, mae = TaskWeightedMSE(tuple(weights)), TaskWeightedMAE(tuple(weights))
    mse.update(p, t)
    mae.update(p, t)
    per_command = GroupedControlErrors(TABLE2_COMMANDS, tuple(weights))
    per_command.update(p, t, torch.from_numpy(np.asarray(command, np.int64)))
    return {**control_results(mse, mae), **per_command.totals()}


def towns_in_order(sets: Sequence[tuple[str, int]], first_number: int = 0) -> dict[str, str]:
    """{file name: town} for consecutive `data_XXXXX.h5` files driven in each (town, files) set, in order."""
    names: dict[str, str] = {}
    number = first_number
    for town, files in sets:
        for _ in range(files):
            names[f"data_{number:05d}.h5"] = town
            number += 1
    return names


def _groups(index: CILIndex, towns: Mapping[str, str] | None) -> dict[str, np.ndarray]:
    """{"all" or a town: (M,) global indices of its valid rows}; towns only when every file has one."""
    valid = np.flatnonzero(index.valid)
    groups = {ALL_TOWNS: valid}
    per_file = file_towns(index.files, towns)
    if all(t is not None for t in per_file):
        row_town = np.array(per_file, dtype=object)[index.file[valid]]
        for town in sorted(set(per_file)):
            groups[town] = valid[row_town == town]
    return groups


def blind_rows(
    root: str | os.PathLike,
    train_split: str = "SeqTrain",
    test_split: str = "SeqVal",
    speed_factor: float = 25.0,
    towns: Mapping[str, str] | None = None,
    weights: Sequence[float] = CODEVILLA_WEIGHTS,
    train_files: int | None = None,
    hold_out: int = 0,
) -> list[dict[str, object]]:
    """Table II rows of both blind predictors (fit on `train_split` less its last `hold_out` files (the agents'
    carved validation set), its first `train_files` files where given, as the agents of a study size; scored on
    `test_split`): one per predictor and group (town "all", then each town), with agent, seed "", step 0, town,
    frames and the metrics."""
    root = Path(root)
    means = command_means(index_split(root / train_split, speed_factor=speed_factor, first_files=train_files,
                                      hold_out=hold_out))
    test = index_split(root / test_split, speed_factor=speed_factor)
    rows: list[dict[str, object]] = []
    for agent in BLIND_AGENTS:
        preds = predict(means, test.command, test.speed if agent == "blind_speed" else None)
        for town, rows_of in _groups(test, towns).items():
            if len(rows_of) == 0:
                continue
            rows.append({"agent": agent, "seed": "", "step": 0, "town": town, "frames": len(rows_of),
                         **score(preds[rows_of], test.target[rows_of], test.command[rows_of], weights)})
    return rows


def blind_validation_errors(root: str | os.PathLike, hold_out: int = 0, train_split: str = "SeqTrain",
                            val_split: str = "SeqVal", speed_factor: float = 25.0, train_files: int | None = None,
                            weights: Sequence[float] = CODEVILLA_WEIGHTS) -> dict[str, float]:
    """`blind_mean`'s errors ({mse, mae, ...}) on the split the agents validated on, the floor of their curves:
    the training split's last `hold_out` files (their carved validation set) or, without them, `val_split`."""
    root = Path(root)
    means = command_means(index_split(root / train_split, speed_factor=speed_factor, first_files=train_files,
                                      hold_out=hold_out))
    val = (index_split(root / train_split, speed_factor=speed_factor, hold_out=hold_out, held_out=True) if hold_out
           else index_split(root / val_split, speed_factor=speed_factor))
    rows = np.flatnonzero(val.valid)
    preds = predict(means, val.command[rows])
    return score(preds, val.target[rows], val.command[rows], weights)
