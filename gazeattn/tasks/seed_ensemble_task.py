"""SeedEnsembleAgentTask: N seeds of one agent trained in one process (gazeattn.models.seed_ensemble), each
seed's results written as if it had trained alone.

Seed s trains as `gazeattn fit --seed_everything s` would: its net initialised after `torch.manual_seed(s)`, its
batches its lone stream (`SeedEnsembleDataModule`: `gazeattn.data.seed_batches`), its loss the task-weighted MSE
of its own batch (the ensemble's loss is the sum over seeds, so each seed's gradient is its lone one), Adam
over the stacked weights (elementwise: N Adams). Validation runs every seed on the same (test split) frames and
writes each seed's `val_curve.csv` into its run folder, `runs/seed{s}`; `write_seed_checkpoints` writes each
seed's `checkpoints/<name>.ckpt` there with a lone AgentTask's layout (`model.` state dict, global step, seed,
training frames, hyperparameters), which `AgentTask` loads with strict=True. What a lone run folder has besides
(its `config.yaml`, which `gazeattn test --ckpt_path` rebuilds the run from) is the command line's to write.
Not covered: photometric augmentation (drawn from one run seed), dropout masks equal to the lone runs' (the
study trains without dropout), a mid-epoch resume of the ensemble itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import lightning
import torch
from lightning.pytorch import LightningModule
from torch import Tensor, nn

from gazeattn.data.driving_batch import ModelBatchCollate
from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.data.seed_batches import seed_loader
from gazeattn.io import atomic_path
from gazeattn.metrics.control import (
    CODEVILLA_WEIGHTS,
    TaskWeightedMAE,
    TaskWeightedMSE,
    control_results,
    task_weighted_mse,
)
from gazeattn.models.cil import CIL, DualBranchCIL
from gazeattn.models.seed_ensemble import Kernels, build
from gazeattn.ownership import claim, refuse_inside
from gazeattn.precision import choose
from gazeattn.runs import CURVE, write_curve_point
from gazeattn.tasks.agent import TRAIN_FRAMES_KEY
from gazeattn.tasks.base import SEED_KEY

NETS = {"CIL": CIL, "DualBranchCIL": DualBranchCIL}
LONE_TASK = "gazeattn.tasks.agent.AgentTask"


class SeedEnsembleDataModule(DrivingDataModule):
    """DrivingDataModule whose training batches hold every seed's lone batch, (N, B, ...); evaluation as lone."""

    def __init__(self, *args: Any, seeds: Sequence[int] = (0,), **kwargs: Any) -> None:
        """seeds: the ensemble's seeds, in its order; the other arguments are DrivingDataModule's."""
        super().__init__(*args, **kwargs)
        self.seeds = [int(s) for s in seeds]

    def train_dataloader(self) -> torch.utils.data.DataLoader:
        hp, dataset = self.hparams, self.datasets["train"]
        mean_map = self.mean_map() if hp.input == "baseline" else None
        collate = ModelBatchCollate(hp.input, hp.lam, mean_map) if self.converts_in_loader() else dataset.collate
        return seed_loader(dataset, self.seeds, hp.batch_size, collate, hp.num_workers, epochs=self._current_epoch)

    def on_after_batch_transfer(self, batch: dict[str, Tensor], dataloader_idx: int) -> dict[str, Tensor]:
        """As DrivingDataModule's, over the N * B samples of a seeds' batch (N, B, ...)."""
        if batch["image"].dtype != torch.uint8 or batch["image"].ndim != 5:
            return super().on_after_batch_transfer(batch, dataloader_idx)
        n = batch["image"].shape[0]
        flat = super().on_after_batch_transfer({k: v.flatten(0, 1) for k, v in batch.items()}, dataloader_idx)
        return {k: v.unflatten(0, (n, -1)) for k, v in flat.items()}


class SeedEnsembleAgentTask(LightningModule):
    """N seeds of a CIL or DualBranchCIL agent (`net`, `width`, `dropout` as the lone model's init args), trained
    on (N, B, ...) batches; `runs`: the folder holding each seed's run folder `seed{s}`."""

    def __init__(self, seeds: Sequence[int], net: Literal["CIL", "DualBranchCIL"] = "CIL", width: float = 1.0,
                 dropout: float = 1.0, agent: str = "raw", lr: float = 2e-4,
                 weights: Sequence[float] = CODEVILLA_WEIGHTS, kernels: Kernels = "lone", threads: int = 1,
                 runs: str | None = None) -> None:
        super().__init__()
        if net not in NETS:
            raise ValueError(f"net: expected one of {', '.join(NETS)}, got {net!r}")
        if lr <= 0 or not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"lr must be > 0 and seeds distinct and not empty, got lr={lr}, seeds={list(seeds)}")
        self.save_hyperparameters()
        self.seeds = [int(s) for s in seeds]
        self.model = build(NETS[net], self.seeds, kernels, threads, width=width, dropout=dropout)
        self.weights = tuple(float(w) for w in weights)
        self.val_metrics = nn.ModuleList(
            nn.ModuleDict({"mse": TaskWeightedMSE(self.weights), "mae": TaskWeightedMAE(self.weights)})
            for _ in self.seeds)
        self.train_frames: int | None = None

    def run_dir(self, seed: int) -> Path | None:
        """Seed `seed`'s run folder (None without `runs`)."""
        return Path(self.hparams.runs) / f"seed{seed}" if self.hparams.runs else None

    def setup(self, stage: str) -> None:
        choice = choose(self.trainer.strategy.root_device.type, "agent", self.trainer.precision)
        self.model.contiguous_norm_below = choice.contiguous_batch_norm_below  # the lone runs' kernels
        self.fused_adam = choice.fused_adam
        datamodule = self.trainer.datamodule
        if stage == "fit" and isinstance(datamodule, DrivingDataModule):
            self.train_frames = datamodule.train_frames()
            if self.hparams.runs and self.trainer.is_global_zero:  # refused before anything is written
                refuse_inside(self.hparams.runs, [datamodule.root], "seed ensemble fit")
                claim(self.hparams.runs, "seed ensemble fit")

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Controls (N, B, 4) of a seeds' batch, float32."""
        return self.model(batch).float()

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        preds = self(batch)
        losses = torch.stack([task_weighted_mse(preds[i], batch["target"][i], self.weights)
                              for i in range(len(self.seeds))])
        self.log("train/loss", losses.mean(), prog_bar=True, batch_size=batch["target"].shape[1])
        return losses.sum()

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        n = len(self.seeds)
        shared = {k: v.expand(n, *v.shape) for k, v in batch.items() if k in ("image", "image_masked", "speed", "command")}
        preds = self(shared)
        for i, metrics in enumerate(self.val_metrics):
            for metric in metrics.values():
                metric.update(preds[i], batch["target"])

    def on_validation_epoch_end(self) -> None:
        for seed, metrics in zip(self.seeds, self.val_metrics, strict=True):
            results = control_results(metrics["mse"], metrics["mae"])
            self.log(f"val_seed{seed}/mae", results["mae"])
            run = self.run_dir(seed)
            if run is not None and not self.trainer.sanity_checking and self.trainer.is_global_zero:
                run.mkdir(parents=True, exist_ok=True)
                write_curve_point(run / CURVE, self.global_step, results)

    def configure_optimizers(self) -> torch.optim.Optimizer:
        fused = {"fused": True} if getattr(self, "fused_adam", False) else {}
        return torch.optim.Adam(self.model.parameters(), lr=self.hparams.lr, **fused)

    def seed_checkpoint(self, i: int) -> dict[str, Any]:
        """Seed i's weights as a lone AgentTask's checkpoint (its state dict, step, seed, training frames and
        hyperparameters; no optimiser or loop state: a lone fit cannot resume from it)."""
        hp = self.hparams
        return {
            "state_dict": {f"model.{k}": v for k, v in self.model.seed_state_dict(i).items()},
            "epoch": self.current_epoch, "global_step": self.global_step,
            "pytorch-lightning_version": lightning.__version__,
            "hyper_parameters": {"agent": hp.agent, "lr": hp.lr, "lr_step": None, "lr_gamma": 0.5,
                                 "weights": self.weights},
            SEED_KEY: self.seeds[i], TRAIN_FRAMES_KEY: self.train_frames,
        }

    def write_seed_checkpoints(self, name: str = "last.ckpt") -> list[Path]:
        """Each seed's checkpoint into `<its run>/checkpoints/<name>` (atomically); the paths written."""
        paths = []
        for i, seed in enumerate(self.seeds):
            path = self.run_dir(seed) / "checkpoints" / name
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                torch.save(self.seed_checkpoint(i), tmp)
            paths.append(path)
        return paths

    def on_train_end(self) -> None:
        if self.hparams.runs and self.trainer.is_global_zero:
            self.write_seed_checkpoints()
