"""SaliencyTask: trains and evaluates any gaze model (DR(eye)VE variants and the Table I baselines)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch import nn
from torchmetrics import MetricCollection, SumMetric

from gazeattn.checkpoints import record_model_class
from gazeattn.metrics.functional import EPS
from gazeattn.metrics.saliency import (
    NSS,
    AUCJudd,
    CorrelationCoefficient,
    FrameScores,
    InformationGain,
    KLDivergence,
    Similarity,
)
from gazeattn.models.gaze_model import GazeModel
from gazeattn.runs import write_table1_row, write_test_scores
from gazeattn.tasks.base import BaseTask


@runtime_checkable
class MeanMapSource(Protocol):
    """A DataModule that gives the training mean fixation map G (Hf, Wf)."""

    def mean_map(self) -> np.ndarray: ...


@runtime_checkable
class DatasetSource(Protocol):
    """A DataModule that names the data set of a split (GazeDataModule: its episodes' readers, 'dreyeve', ...)."""

    def dataset_name(self, split: str) -> str: ...


TRAINED_ON_KEY = "trained_on"  # checkpoint key of the data set a gaze model was trained on


@runtime_checkable
class FrameIdSource(Protocol):
    """A DataModule that names each test frame: (episode names (E,), (N, 2) int (episode index, frame index))."""

    def frame_ids(self, split: str) -> tuple[list[str], np.ndarray]: ...


class SaliencyTask(BaseTask):
    """One LightningModule for every gaze model: Adam, KL (or the model's own `loss`), Table I metrics.

    Validation and test log KLD, CC, NSS, SIM and IG (against the DataModule's mean map G) on all frames
    (`val/kld`, ...) and on driving frames only (`val_driving/kld`, ...); the test adds AUC-Judd and writes
    the model's Table I row to the run's log folder (`table1_row.csv`, `table1_row.md`) and each test frame's
    KLD and CC with its driving flag and command (`test_scores.npz`; with its episode and frame where the
    DataModule names them, `frame_ids`), in the test loader's order (under DDP as AgentTask's test frames).
    The row names the test split's data set (`dataset`, where the DataModule names it: `dataset_name`); a test
    on another data set than the training split's (kept in the checkpoint) writes `table1_row.<data set>.csv`
    and `test_scores.<data set>.npz` instead, so the run keeps one row per test data set (gazeattn.runs).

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

    model_kind = "gaze"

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
        if not isinstance(model, GazeModel):
            raise ValueError(f"model: {type(model).__name__} is no gazeattn GazeModel (gazeattn.models.gaze_model)")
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
        self.test_scores = FrameScores(("position", "command", "driving"), eps=eps)
        self.frames_seen = 0  # this process's test frames so far (their positions in the loader's order)
        self.trained_on: str | None = None  # the training split's data set (None: unknown)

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
        super().setup(stage)
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        if stage == "fit" and isinstance(datamodule, DatasetSource):
            self.trained_on = datamodule.dataset_name("train")
        if not isinstance(datamodule, MeanMapSource):
            if stage != "predict":
                raise ValueError("data: SaliencyTask needs a DataModule with mean_map() (the IG baseline G)")
            return
        mean = torch.as_tensor(datamodule.mean_map(), dtype=torch.float32)
        self.mean_map = (mean / mean.sum()).to(self.device)
        self.model.set_mean_map(mean)

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Batch dict -> the model's output maps, float32 (under bf16 autocast too: the KL of bf16 maps is off by ~1%)."""
        return {k: v.float() for k, v in self.model(batch).items()}

    def loss(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The model's training loss (DR(eye)VE's KL unless the model has its own), with this task's eps."""
        return self.model.loss(out, batch, self.hparams.eps)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor | None:
        """The loss of one batch; None (the step is skipped) for a model with nothing to train (the mean map)."""
        out = self(batch)
        loss = self.loss(out, batch)
        self.log("train/loss", loss, prog_bar=True, batch_size=batch["target"].shape[0])
        return loss if self.trainable_parameters() else None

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
            world = self.trainer.world_size if self._trainer is not None else 1
            local = self.frames_seen + torch.arange(size, device=pred.device)
            self.frames_seen += size
            self.test_scores.update(pred, batch["target"], position=local * world + self.global_rank,
                                    command=batch["command"], driving=batch["driving"])
        return {"full": pred}

    def _test_scores(self) -> tuple[dict[str, np.ndarray], list[str]]:
        """The test frames' {kld, cc, command, driving, and episode, frame where the DataModule names them},
        gathered over ranks, in the loader's order, and the episodes' names; then reset."""
        scores = self.test_scores.arrays()
        self.test_scores.reset()
        order = np.argsort(scores["position"], kind="stable")
        scores = {k: v[order] for k, v in scores.items()}
        position = scores.pop("position")
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        if not isinstance(datamodule, FrameIdSource):
            return scores, []
        episodes, ids = datamodule.frame_ids("test")
        if len(ids):  # DDP's padding repeats the first frames: position % N
            scores["episode"], scores["frame"] = ids[position % len(ids)].T
        return scores, list(episodes)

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

    def on_test_epoch_start(self) -> None:
        self.frames_seen = 0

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
        scores, episodes = self._test_scores()
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        row["dataset"] = datamodule.dataset_name("test") if isinstance(datamodule, DatasetSource) else ""
        suffix = self.row_suffix(str(row["dataset"]))

        def write(run: Path) -> None:
            write_table1_row(run, row, suffix)
            write_test_scores(run, scores, episodes, suffix)

        self.write_run_file(write)

    def row_suffix(self, dataset: str) -> str | None:
        """The suffix of the row files of a test on `dataset`: None (`table1_row.csv`) on the data set the model
        was trained on, or where either is unknown; else the data set's name."""
        return None if not dataset or not self.trained_on or dataset == self.trained_on else dataset

    def predict_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        """Batch dict -> (B, Hf, Wf) predicted maps."""
        return self(batch)["full"]

    def lr_scheduler(self, optimizer: torch.optim.Optimizer) -> dict[str, Any] | None:
        """ReduceLROnPlateau on val/kld (DR(eye)VE's schedule) when plateau_patience is set."""
        if self.hparams.plateau_patience is None:
            return None
        scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
            optimizer,
            factor=self.hparams.plateau_factor,
            patience=self.hparams.plateau_patience,
            min_lr=self.hparams.min_lr,
        )
        return {"scheduler": scheduler, "monitor": "val/kld"}

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Record the seed, the training data set and the model's class (so MultiBranch can refuse a checkpoint
        of another model)."""
        super().on_save_checkpoint(checkpoint)
        checkpoint[TRAINED_ON_KEY] = self.trained_on
        record_model_class(checkpoint, self.model)

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Take the seed, and the training data set unless a fit already set its own (a fit resumed or
        fine-tuned on another data set trains on that one); older checkpoints name none."""
        super().on_load_checkpoint(checkpoint)
        if self.trained_on is None:
            self.trained_on = checkpoint.get(TRAINED_ON_KEY)
