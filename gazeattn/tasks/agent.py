"""AgentTask: trains a CIL or dual-branch agent on driving batches, validating every N steps on the data module's
validation split (held-out training files, or the test split as the paper did: DrivingDataModule's `val_files`).

Loss: the task-weighted MSE of the command's head (`gazeattn.metrics.control`), Adam (lr 2e-4 as the
paper), an optional step decay. A net with a gaze loss (`forward_with_loss(batch) -> (controls, gaze loss)`, the
train-only methods of gazeattn.models.gaze_agents) trains on w_bc * MSE + w_gaze * gaze loss, its `loss_weights`,
from one forward; `train/bc_loss` and `train/gaze_loss` are logged beside the total `train/loss`.
Validation and test log the task-weighted MSE and MAE and the per-task errors against the global step
(tensorboard, and `val_curve.csv` in the run folder: the paper's Figure 7).
`gazeattn test` writes the run's Table II rows (`table2_row.csv` / `.md`: the whole test split, then each town,
each with the errors of its frames per command, and the training frames the fit sampled, kept in its checkpoints)
and each test frame's errors (`test_frames.npz`) into the run it tests (gazeattn.runs). The frames are in the test loader's order; under DDP rank r's j-th frame is put at
j * world_size + r, the order of Lightning's DistributedSampler without shuffling, whose padding (the first
frames again, where the split does not divide evenly) stays at the end, as the synced metrics count it too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.metrics.control import (
    CODEVILLA_WEIGHTS,
    FrameErrors,
    GroupedControlErrors,
    TaskWeightedMAE,
    TaskWeightedMSE,
    control_results,
    task_weighted_mse,
)
from gazeattn.runs import (
    ALL_TOWNS,
    CURVE,
    TABLE2_COMMANDS,
    write_curve_point,
    write_table2_row,
    write_test_frames,
)
from gazeattn.tasks.base import BaseTask

TRAIN_FRAMES_KEY = "train_frames"  # checkpoint key: the training frames the fit sampled, for the test's rows


class AgentTask(BaseTask):
    """A driving agent (`model`: CIL, DualBranchCIL or a gaze_agents net) trained by imitation on (B, 4) control
    targets."""

    def __init__(
        self,
        model: nn.Module,
        agent: str = "raw",
        lr: float = 2e-4,
        lr_step: int | None = None,
        lr_gamma: float = 0.5,
        weights: Sequence[float] = CODEVILLA_WEIGHTS,
    ) -> None:
        """agent: the name of the run's Table II row; lr_step: halve (lr_gamma) the lr every lr_step steps."""
        super().__init__()
        if lr <= 0 or (lr_step is not None and lr_step < 1):
            raise ValueError(f"lr must be > 0 and lr_step >= 1 or null, got lr={lr}, lr_step={lr_step}")
        self.save_hyperparameters(ignore=["model"])
        self.model = model
        self.weights = tuple(float(w) for w in weights)
        self.metrics = nn.ModuleDict(
            {f"{stage}_{kind}": cls(self.weights) for stage in ("val", "test")
             for kind, cls in (("mse", TaskWeightedMSE), ("mae", TaskWeightedMAE))}
        )
        self.towns: list[str] = []  # the test split's towns, when its files say (the test adds a row per town)
        self.command_errors = GroupedControlErrors(TABLE2_COMMANDS, self.weights)
        self.town_errors = GroupedControlErrors((), self.weights)
        self.town_command_errors = GroupedControlErrors((), self.weights)
        self.test_frames = FrameErrors(("position", "command", "town"), self.weights)
        self.frames_seen = 0  # this process's test frames so far (their positions in the loader's order)
        self.train_frames: int | None = None  # the training split's frames (fit), or the tested checkpoint's

    def setup(self, stage: str) -> None:
        super().setup(stage)
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        if stage == "fit" and isinstance(datamodule, DrivingDataModule):
            self.train_frames = datamodule.train_frames()
        if stage == "test" and isinstance(datamodule, DrivingDataModule):
            self.towns = datamodule.town_names("test")
            self.town_errors = GroupedControlErrors(self.towns, self.weights)
            self.town_command_errors = GroupedControlErrors(
                [f"{t}/{c}" for t in self.towns for c in TABLE2_COMMANDS], self.weights)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        super().on_save_checkpoint(checkpoint)
        checkpoint[TRAIN_FRAMES_KEY] = self.train_frames

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        super().on_load_checkpoint(checkpoint)
        self.train_frames = checkpoint.get(TRAIN_FRAMES_KEY, self.train_frames)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Controls (B, 4) of a driving batch, float32 (also under bf16 autocast)."""
        return self.model(batch).float()

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        target = batch["target"]
        with_loss = getattr(self.model, "forward_with_loss", None)
        if with_loss is None:
            loss = task_weighted_mse(self(batch), target, self.weights)
            self.log("train/loss", loss, prog_bar=True, batch_size=len(target))
            return loss
        preds, gaze = with_loss(batch)
        bc = task_weighted_mse(preds.float(), target, self.weights)
        bc_weight, gaze_weight = self.model.loss_weights
        loss = bc_weight * bc + gaze_weight * gaze.float()
        self.log("train/loss", loss, prog_bar=True, batch_size=len(target))
        self.log_dict({"train/bc_loss": bc, "train/gaze_loss": gaze.float()}, batch_size=len(target))
        return loss

    def _eval_step(self, stage: str, batch: dict[str, Tensor]) -> None:
        preds = self(batch)
        self.metrics[f"{stage}_mse"].update(preds, batch["target"])
        self.metrics[f"{stage}_mae"].update(preds, batch["target"])

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self._eval_step("val", batch)

    def on_test_epoch_start(self) -> None:
        self.frames_seen = 0

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        preds, target, command = self(batch), batch["target"], batch["command"]
        for kind in ("mse", "mae"):
            self.metrics[f"test_{kind}"].update(preds, target)
        self.command_errors.update(preds, target, command)  # none (4) is in no group
        town = batch["town"] if self.towns and "town" in batch else torch.full_like(command, -1)
        if self.towns:
            n = len(TABLE2_COMMANDS)  # group t * n + c: command c in town t
            self.town_errors.update(preds, target, town)
            self.town_command_errors.update(preds, target, torch.where(command < n, town * n + command, -1))
        world = self.trainer.world_size if self._trainer is not None else 1
        local = self.frames_seen + torch.arange(len(preds), device=preds.device)
        self.frames_seen += len(preds)
        self.test_frames.update(preds, target, position=local * world + self.global_rank, command=command, town=town)

    def _results(self, stage: str) -> dict[str, float]:
        """{mse, mae, mse_<task>, mae_<task>} of the stage's metrics, "val" or "test" (synced over ranks), then reset."""
        return control_results(self.metrics[f"{stage}_mse"], self.metrics[f"{stage}_mae"])

    def _test_frames(self) -> dict[str, np.ndarray]:
        """The test frames' {ae, se, command, town} (N,), gathered over ranks, in the loader's order; then reset."""
        frames = {k: v.cpu().numpy() for k, v in self.test_frames.compute().items()}
        self.test_frames.reset()
        order = np.argsort(frames.pop("position"), kind="stable")
        return {k: v[order] for k, v in frames.items()}

    def on_validation_epoch_end(self) -> None:
        results = self._results("val")
        self.log_dict({f"val/{k}": v for k, v in results.items() if k != "mae"})
        self.log("val/mae", results["mae"], prog_bar=True)
        if not self.trainer.sanity_checking:
            self.write_run_file(lambda run: write_curve_point(run / CURVE, self.global_step, results))

    def on_test_epoch_end(self) -> None:
        results = {**self._results("test"), **self.command_errors.totals()}
        self.log_dict({f"test/{k}": v for k, v in results.items()})
        step = self.trained_steps if self.trained_steps is not None else self.global_step
        trained_on = math.nan if self.train_frames is None else self.train_frames  # NaN: an empty cell
        head = {"agent": self.hparams.agent, "seed": self.seed, "step": step, "train_frames": trained_on}
        rows = [{**head, "town": ALL_TOWNS, **results}]
        for town in self.towns:  # the paper's test set mixes both towns; apart, the new one says if agents generalise
            per_town = {**self.town_errors.results(town), **self.town_command_errors.totals(f"{town}/")}
            self.log_dict({f"test_{town}/{k}": v for k, v in per_town.items()})
            rows.append({**head, "town": town, **per_town})
        frames = self._test_frames()

        def write(run: Path) -> None:
            write_table2_row(run, rows)
            write_test_frames(run, frames, self.towns)

        self.write_run_file(write)

    def lr_scheduler(self, optimizer: torch.optim.Optimizer) -> dict | None:
        """Halve (lr_gamma) the learning rate every lr_step steps, when lr_step is set."""
        if self.hparams.lr_step is None:
            return None
        decay = torch.optim.lr_scheduler.StepLR(optimizer, self.hparams.lr_step, gamma=self.hparams.lr_gamma)
        return {"scheduler": decay, "interval": "step"}
