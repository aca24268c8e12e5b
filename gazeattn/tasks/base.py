"""BaseTask: what every gazeattn LightningModule shares (torchgeo's BaseTask is the model).

- the run seed (`seed_everything`'s), kept in checkpoints, so a later `gazeattn test` knows what it tests;
- dropout and other torch draws reseeded from (seed, global step) before every training step: a resumed run
  repeats the uninterrupted one;
- the run folder, where `gazeattn test` writes its rows: the folder of the checkpoint under test when it lies
  in a run's `checkpoints/`, else the logger's (gazeattn.runs), written by rank 0 alone;
- Adam over the trainable parameters, with the scheduler a subclass gives in `lr_scheduler`;
- the model's memory format and kernels as `gazeattn.precision` chooses for this kind of model (`model_kind`),
  the training device and the fit's precision: channels-last, fused Adam, batch norm on contiguous activations.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from lightning.pytorch import LightningModule
from torch import nn

from gazeattn.data.resumable import reseed, run_seed
from gazeattn.precision import Choice, ModelKind, choose, contiguous_batch_norm, to_channels_last
from gazeattn.runs import trainer_run_dir

SEED_KEY = "seed"  # checkpoint key of the training seed


class BaseTask(LightningModule):
    """Shared hooks; subclasses set `self.hparams.lr` (and optionally `weight_decay`) and train `self.model`."""

    model_kind: ModelKind = "agent"  # which measurements of gazeattn.precision apply to the model

    def __init__(self) -> None:
        super().__init__()
        self.seed: int | None = None
        self.trained_steps: int | None = None  # global step of the loaded checkpoint (test after fit)

    def setup(self, stage: str) -> None:
        if stage == "fit" or self.seed is None:
            self.seed = run_seed(None)
        choice = self.choice()
        if choice is not None and choice.channels_last:
            to_channels_last(self.model)
        if choice is not None and choice.contiguous_batch_norm_below:
            contiguous_batch_norm(self.model, choice.contiguous_batch_norm_below)

    def choice(self) -> Choice | None:
        """`gazeattn.precision`'s choice for this model on the trainer's device at its precision (None: no trainer)."""
        if self._trainer is None:
            return None
        return choose(self.trainer.strategy.root_device.type, self.model_kind, self.trainer.precision)

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> None:
        reseed(self.global_step)  # dropout as a function of (seed, step): a resumed run repeats the masks

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[SEED_KEY] = self.seed  # the training seed, for the rows of a later `gazeattn test`

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self.seed = checkpoint.get(SEED_KEY, self.seed)
        self.trained_steps = checkpoint.get("global_step")

    def run_dir(self) -> Path | None:
        """The run folder results go to: the tested checkpoint's run (`<run>/checkpoints/x.ckpt`), else the
        logger's folder. Every rank must call it (the logger's folder is a collective under DDP)."""
        return trainer_run_dir(self.trainer)

    def write_run_file(self, write: Callable[[Path], object]) -> None:
        """Call `write(run folder)` on rank 0 (every rank must call this: see `run_dir`)."""
        folder = self.run_dir()
        if self.trainer.is_global_zero and folder is not None:
            write(folder)

    def trainable_parameters(self) -> list[nn.Parameter]:
        """The parameters the optimizer updates."""
        return [p for p in self.model.parameters() if p.requires_grad]

    def lr_scheduler(self, optimizer: torch.optim.Optimizer) -> dict[str, Any] | None:
        """A Lightning lr_scheduler config for the optimizer, or None (constant learning rate)."""
        return None

    def configure_optimizers(self) -> Any:
        params = self.trainable_parameters()
        if not params:  # nothing to train (the mean map): `fit` with 0 steps, or test only
            return None
        choice = self.choice()
        fused = {"fused": True} if choice is not None and choice.fused_adam else {}  # else torch's default
        optimizer = torch.optim.Adam(params, lr=self.hparams.lr, weight_decay=self.hparams.get("weight_decay", 0.0),
                                     **fused)
        scheduler = self.lr_scheduler(optimizer)
        return optimizer if scheduler is None else {"optimizer": optimizer, "lr_scheduler": scheduler}
