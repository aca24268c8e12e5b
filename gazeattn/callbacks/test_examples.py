"""At test time, keep a few frames with their predicted and ground-truth maps for the report (Figure 5)."""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np
import torch
from lightning.pytorch import Callback, LightningModule, Trainer

from gazeattn.io import atomic_path
from gazeattn.runs import EXAMPLES, trainer_run_dir


class SaliencyTestExamples(Callback):
    """Writes `<run>/test_examples.h5`: `frames` (N, H, W, 3) uint8, `predicted` and `ground_truth` (N, H, W).

    The examples are the first sample of every `every`-th test batch (driving frames first when
    `driving_first`), so they spread over the test episodes.
    """

    def __init__(self, num_examples: int = 4, every: int = 10, driving_first: bool = True):
        super().__init__()
        if num_examples < 1 or every < 1:
            raise ValueError(f"num_examples, every: expected >= 1, got {num_examples}, {every}")
        self.num_examples, self.every, self.driving_first = num_examples, every, driving_first
        self._kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def on_test_epoch_start(self, trainer: Trainer, pl_module: LightningModule) -> None:
        self._kept = []

    def on_test_batch_end(self, trainer: Trainer, pl_module: LightningModule, outputs: Any, batch: Any,
                          batch_idx: int, dataloader_idx: int = 0) -> None:
        if batch_idx % self.every or len(self._kept) >= self.num_examples or "rgb_last" not in batch:
            return
        i = 0
        if self.driving_first and "driving" in batch and bool(batch["driving"].any()):
            i = int(torch.nonzero(batch["driving"])[0])
        frame = (batch["rgb_last"][i].detach().float().clamp(0, 1) * 255).round().byte().permute(1, 2, 0)
        self._kept.append((frame.cpu().numpy(), outputs["full"][i].detach().float().cpu().numpy(),
                           batch["target"][i].detach().float().cpu().numpy()))

    def on_test_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        run = trainer_run_dir(trainer)  # a collective under DDP (broadcast): every rank asks, or rank 0 hangs
        if not trainer.is_global_zero or not self._kept or run is None:
            return
        frames, predicted, truth = (np.stack(x) for x in zip(*self._kept, strict=True))
        with atomic_path(run / EXAMPLES) as tmp, h5py.File(tmp, "w") as f:
            f["frames"], f["predicted"], f["ground_truth"] = frames, predicted, truth
