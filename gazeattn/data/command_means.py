"""The mean control target of each high-level command in a CIL split: what an image-blind predictor outputs
(Table II's `blind_mean` row and the closed loop's blind agent both use it)."""

from __future__ import annotations

import numpy as np

from gazeattn.data.cil_hdf5 import CILIndex
from gazeattn.errors import DataError
from gazeattn.vocab import COMMANDS


def command_means(index: CILIndex) -> np.ndarray:
    """(5, 4) mean target of the valid rows of each command; the overall mean where a command has none."""
    target, command = index.target[index.valid].astype(np.float64), index.command[index.valid]
    if len(target) == 0:
        raise DataError(index.root, "no valid training frames to average")
    means = np.repeat(target.mean(axis=0, keepdims=True), len(COMMANDS), axis=0)
    for c in np.unique(command):
        means[c] = target[command == c].mean(axis=0)
    return means.astype(np.float32)
