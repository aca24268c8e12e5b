"""AgentTask: trains a CIL or dual-branch agent on driving batches; validation on the test split every N steps.

Loss: the task-weighted MSE of the command's head (`gazeattn.metrics.control`), Adam (lr 2e-4 as the
paper), an optional step decay. Validation and test log the task-weighted MSE and MAE and the per-task
errors against the global step (tensorboard, and `val_curve.csv` in the run folder: the paper's Figure 7).
`gazeattn test` writes the run's Table II row (`table2_row.csv` / `.md`) into the run it tests (gazeattn.runs).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.metrics.control import CODEVILLA_WEIGHTS, TaskWeightedMAE, TaskWeightedMSE, task_weighted_mse
from gazeattn.runs import ALL_TOWNS, CURVE, write_curve_point, write_table2_row
from gazeattn.tasks.base import BaseTask


class AgentTask(BaseTask):
    """A driving agent (`model`: CIL or DualBranchCIL) trained by imitation on (B, 4) control targets."""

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
        self.town_metrics = nn.ModuleDict()

    def setup(self, stage: str) -> None:
        super().setup(stage)
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        if stage == "test" and isinstance(datamodule, DrivingDataModule):
            self.towns = datamodule.town_names("test")
            self.town_metrics = nn.ModuleDict(
                {f"{t}_{kind}": cls(self.weights) for t in self.towns
                 for kind, cls in (("mse", TaskWeightedMSE), ("mae", TaskWeightedMAE))}
            )

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Controls (B, 4) of a driving batch, float32 (also under bf16 autocast)."""
        return self.model(batch).float()

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        loss = task_weighted_mse(self(batch), batch["target"], self.weights)
        self.log("train/loss", loss, prog_bar=True, batch_size=len(batch["target"]))
        return loss

    def _eval_step(self, stage: str, batch: dict[str, Tensor]) -> None:
        preds = self(batch)
        self.metrics[f"{stage}_mse"].update(preds, batch["target"])
        self.metrics[f"{stage}_mae"].update(preds, batch["target"])

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self._eval_step("val", batch)

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        preds = self(batch)
        for kind in ("mse", "mae"):
            self.metrics[f"test_{kind}"].update(preds, batch["target"])
        if self.towns and "town" in batch:
            for k, town in enumerate(self.towns):
                rows = batch["town"] == k
                if rows.any():
                    for kind in ("mse", "mae"):
                        self.town_metrics[f"{town}_{kind}"].update(preds[rows], batch["target"][rows])

    def _results(self, stage: str) -> dict[str, float]:
        """{mse, mae, mse_<task>, mae_<task>} of the stage's metrics (synced over ranks), then reset; `stage`
        "val", "test" or a test town."""
        out: dict[str, float] = {}
        for kind in ("mse", "mae"):
            metric = self.metrics[f"{stage}_{kind}"] if stage in ("val", "test") else self.town_metrics[f"{stage}_{kind}"]
            out[kind] = float(metric.compute())
            out.update({f"{kind}_{task}": float(v) for task, v in metric.compute_per_task().items()})
            metric.reset()
        return out

    def on_validation_epoch_end(self) -> None:
        results = self._results("val")
        self.log_dict({f"val/{k}": v for k, v in results.items() if k != "mae"})
        self.log("val/mae", results["mae"], prog_bar=True)
        if not self.trainer.sanity_checking:
            self.write_run_file(lambda run: write_curve_point(run / CURVE, self.global_step, results))

    def on_test_epoch_end(self) -> None:
        results = self._results("test")
        self.log_dict({f"test/{k}": v for k, v in results.items()})
        step = self.trained_steps if self.trained_steps is not None else self.global_step
        head = {"agent": self.hparams.agent, "seed": self.seed, "step": step}
        rows = [{**head, "town": ALL_TOWNS, **results}]
        for town in self.towns:  # the paper's test set mixes both towns; apart, the new one says if agents generalise
            per_town = self._results(town)
            self.log_dict({f"test_{town}/{k}": v for k, v in per_town.items()})
            rows.append({**head, "town": town, **per_town})
        self.write_run_file(lambda run: write_table2_row(run, rows))

    def lr_scheduler(self, optimizer: torch.optim.Optimizer) -> dict | None:
        """Halve (lr_gamma) the learning rate every lr_step steps, when lr_step is set."""
        if self.hparams.lr_step is None:
            return None
        decay = torch.optim.lr_scheduler.StepLR(optimizer, self.hparams.lr_step, gamma=self.hparams.lr_gamma)
        return {"scheduler": decay, "interval": "step"}
