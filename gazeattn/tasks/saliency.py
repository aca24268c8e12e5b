"""SaliencyTask: trains and evaluates any gaze model (DR(eye)VE variants and the Table I baselines)."""

from __future__ import annotations

from typing import Any

import torch
from lightning.pytorch import LightningModule
from torch import nn
from torchmetrics import MetricCollection, SumMetric

from gazeattn.data.resumable import reseed
from gazeattn.metrics.functional import EPS, kld
from gazeattn.metrics.saliency import (
    NSS,
    AUCJudd,
    CorrelationCoefficient,
    InformationGain,
    KLDivergence,
    Similarity,
)
from gazeattn.models.dreyeve import model_class_name
from gazeattn.reports.table1 import write_row


def saliency_loss(
    out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor], eps: float = EPS
) -> torch.Tensor:
    """DR(eye)VE loss: mean KL(target || full) plus mean KL(target_crop || crop) when the model gives a crop map."""
    loss = kld(out["full"], batch["target"], eps).mean()
    if "crop" in out:
        loss = loss + kld(out["crop"], batch["target_crop"], eps).mean()
    return loss


class SaliencyTask(LightningModule):
    """One LightningModule for every gaze model: Adam, KL (or the model's own `loss`), Table I metrics.

    Validation and test log KLD, CC, NSS, SIM and IG (against the DataModule's mean map G) on all frames
    (`val/kld`, ...) and on driving frames only (`val_driving/kld`, ...); the test adds AUC-Judd and writes
    the model's Table I row to the run's log folder (`table1_row.csv`, `table1_row.md`).

    Args:
        model: the gaze model, `forward(batch) -> {"full": (B, Hf, Wf), "crop": (B, h, w) optional}`.
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        plateau_patience: when set, ReduceLROnPlateau on `val/kld` with this patience (validation runs).
        plateau_factor: the plateau's learning-rate factor (DR(eye)VE: 0.5).
        min_lr: the plateau's lowest learning rate (DR(eye)VE: 1e-6).
        eps: the KL regulariser of the loss and the KLD/IG metrics.
        name: the model's name in Table I (default: its class name).
    """

    def __init__(
        self,
        model: nn.Module,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        plateau_patience: int | None = None,
        plateau_factor: float = 0.5,
        min_lr: float = 1e-6,
        eps: float = EPS,
        name: str | None = None,
    ):
        super().__init__()
        self.save_hyperparameters(ignore=["model"])
        self.model = model
        self.name = name or type(model).__name__
        self.register_buffer("mean_map", torch.empty(0), persistent=False)
        self.metrics = nn.ModuleDict(
            {
                f"{stage}{split}": self._metrics(eps, auc=stage == "test").clone(prefix=f"{stage}{split}/")
                for stage in ("val", "test")
                for split in ("", "_driving")
            }
        )
        self.frames = nn.ModuleDict({"all": SumMetric(), "driving": SumMetric()})

    @staticmethod
    def _metrics(eps: float, auc: bool) -> MetricCollection:
        metrics = {
            "kld": KLDivergence(eps=eps),
            "cc": CorrelationCoefficient(),
            "nss": NSS(),
            "sim": Similarity(),
            "ig": InformationGain(eps=eps),
        }
        if auc:
            metrics["auc"] = AUCJudd()
        return MetricCollection(metrics)

    def setup(self, stage: str) -> None:
        """Take the mean training map G from the DataModule (IG baseline; the prediction of MeanMap, DeepGaze's bias)."""
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        if datamodule is None or not hasattr(datamodule, "mean_map"):
            if stage != "predict":
                raise ValueError("data: SaliencyTask needs a DataModule with mean_map() (the IG baseline G)")
            return
        mean = torch.as_tensor(datamodule.mean_map(), dtype=torch.float32)
        self.mean_map = (mean / mean.sum()).to(self.device)
        if hasattr(self.model, "set_mean_map"):
            self.model.set_mean_map(mean)

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Batch dict -> the model's output maps."""
        return self.model(batch)

    def loss(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The model's own `loss(out, batch)` if it has one, else the DR(eye)VE KL loss."""
        if hasattr(self.model, "loss"):
            return self.model.loss(out, batch)
        return saliency_loss(out, batch, self.hparams.eps)

    def on_train_batch_start(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        reseed(self.global_step)  # dropout as a function of (seed, step): a resumed run repeats the masks

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor | None:
        """The loss of one batch; None (the step is skipped) for a model with nothing to train (the mean map)."""
        out = self(batch)
        loss = self.loss(out, batch)
        self.log("train/loss", loss, prog_bar=True, batch_size=batch["target"].shape[0])
        return loss if self._trainable() else None

    def _trainable(self) -> list[nn.Parameter]:
        return [p for p in self.model.parameters() if p.requires_grad]

    def _evaluate(self, stage: str, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = self(batch)
        size = batch["target"].shape[0]
        self.log(f"{stage}/loss", self.loss(out, batch), batch_size=size, sync_dist=True)
        pred = out["full"].detach()
        kwargs: dict[str, Any] = {"fixations": batch["fixations"], "baseline": self.mean_map}
        self.metrics[stage].update(pred, batch["target"], **kwargs)
        self.metrics[f"{stage}_driving"].update(pred, batch["target"], valid=batch["driving"], **kwargs)
        if stage == "test":
            self.frames["all"].update(float(size))
            self.frames["driving"].update(batch["driving"].sum().float())
        return {"full": pred}

    def _log_metrics(self, stage: str) -> dict[str, float]:
        values: dict[str, float] = {}
        for split in ("", "_driving"):
            collection = self.metrics[f"{stage}{split}"]
            computed = {k: float(v) for k, v in collection.compute().items()}
            self.log_dict(computed, sync_dist=True)
            collection.reset()
            values.update(computed)
        return values

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> dict[str, torch.Tensor]:
        return self._evaluate("val", batch)

    def on_validation_epoch_end(self) -> None:
        self._log_metrics("val")

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> dict[str, torch.Tensor]:
        return self._evaluate("test", batch)

    def on_test_epoch_end(self) -> None:
        """Log the test metrics and write this model's Table I row into the run's log folder."""
        values = self._log_metrics("test")
        row: dict[str, object] = {"model": self.name}
        for key, value in values.items():
            split, metric = key.split("/")
            row[metric + split[len("test") :]] = value
        row["frames"] = int(self.frames["all"].compute())
        row["driving_frames"] = int(self.frames["driving"].compute())
        for metric in self.frames.values():
            metric.reset()
        log_dir = self.trainer.log_dir  # a collective under DDP (broadcast): every rank asks, or rank 0 hangs
        if self.trainer.is_global_zero and log_dir is not None:
            write_row(log_dir, row)

    def predict_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        """Batch dict -> (B, Hf, Wf) predicted maps."""
        return self(batch)["full"]

    def configure_optimizers(self) -> Any:
        params = self._trainable()
        if not params:  # the mean map: nothing to train (`fit` with 0 steps, or test only)
            return None
        optimizer = torch.optim.Adam(params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        if self.hparams.plateau_patience is None:
            return optimizer
        scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
            optimizer,
            factor=self.hparams.plateau_factor,
            patience=self.hparams.plateau_patience,
            min_lr=self.hparams.min_lr,
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "monitor": "val/kld"}}

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Record the model's class, so MultiBranch can refuse a checkpoint of another model."""
        checkpoint["model_class"] = model_class_name(self.model)
