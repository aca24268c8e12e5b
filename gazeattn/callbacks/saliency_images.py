"""At each validation, log a grid of frames blended with the predicted and the ground-truth maps."""

from __future__ import annotations

from typing import Any

import torch
from lightning.pytorch import Callback, LightningModule, Trainer
from lightning.pytorch.loggers import TensorBoardLogger

from gazeattn.overlays import blend


def grid(frames: torch.Tensor, pred: torch.Tensor, target: torch.Tensor, pad: int = 2) -> torch.Tensor:
    """One row per sample: frame + predicted map | frame + ground truth -> (3, B (H + pad), 2 (W + pad))."""
    pairs = torch.stack([blend(frames, pred), blend(frames, target)], dim=1)  # (B, 2, 3, H, W)
    pairs = torch.nn.functional.pad(pairs, (0, pad, 0, pad), value=1.0)
    b, n, c, h, w = pairs.shape
    return pairs.permute(2, 0, 3, 1, 4).reshape(c, b * h, n * w)


class SaliencyImages(Callback):
    """Logs `num_images` validation samples (the first batch) as prediction / ground-truth overlays to TensorBoard.

    Frames come from `rgb_last` when the batch has it, else a grey background.
    """

    def __init__(self, num_images: int = 4, tag: str = "val/overlays"):
        super().__init__()
        if num_images < 1:
            raise ValueError(f"num_images: expected >= 1, got {num_images}")
        self.num_images, self.tag = num_images, tag
        self._sample: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None

    def on_validation_batch_end(
        self,
        trainer: Trainer,
        pl_module: LightningModule,
        outputs: Any,
        batch: Any,
        batch_idx: int,
        dataloader_idx: int = 0,
    ) -> None:
        if batch_idx != 0 or dataloader_idx != 0 or trainer.sanity_checking:
            return
        n = self.num_images
        pred = outputs["full"][:n].detach().float().cpu()
        target = batch["target"][:n].detach().float().cpu()
        if "rgb_last" in batch:
            frames = batch["rgb_last"][:n].detach().float().cpu()
        else:
            frames = torch.full((pred.shape[0], 3, *pred.shape[-2:]), 0.5)
        self._sample = (frames, pred, target)

    def on_validation_epoch_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        if self._sample is None or not trainer.is_global_zero:
            return
        image = grid(*self._sample)
        self._sample = None
        for logger in trainer.loggers:
            if isinstance(logger, TensorBoardLogger):
                logger.experiment.add_image(self.tag, image, global_step=trainer.global_step)
