"""DrivingDataModule: CoRL2017 frames for the agents, raw or masked with the precomputed attention maps.

`input` picks what the agent sees (the paper's five agents): `raw`; `hard` (I * F), `soft`
(lam * I + (1 - lam) * I * F), `baseline` (I * G, G the gaze training set's mean fixation map), all by
`gazeattn.masks`; `dual` gives both `image` (raw) and `image_masked` (hard), `dual_raw` the raw frame as both
(the capacity control of the dual-branch agent). The attention sidecars
(docs/attention.md) are read lazily like the frames. `convert_on` says where the frames become float and get
masked: `device` (the loaders deliver the stored bytes, uint8 frames and maps, and `on_after_batch_transfer`
converts and masks them on the training device), `loader` (in the workers), `auto` (device on an
accelerator, loader on a CPU: `gazeattn.data.driving_batch` says why). Batches follow docs/design.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from lightning.pytorch import LightningDataModule
from torch.utils.data import DataLoader, Dataset

from gazeattn.data.cil_hdf5 import CILFrames, CILIndex, file_towns, index_split
from gazeattn.data.driving_batch import (
    ATTENTION_INPUTS,
    Input,
    ModelBatchCollate,
    SampleBatch,
    check_input,
    collate,
    to_model_batch,
)
from gazeattn.data.photometric import Photometric
from gazeattn.data.resumable import ResumableTraining, run_seed
from gazeattn.data.sidecars import AttentionMaps, read_mean_map
from gazeattn.workers import DieWithLoader, available_cores, loader_workers

ConvertOn = Literal["auto", "device", "loader"]


class DrivingDataset(Dataset):
    """Driving samples of the valid rows of an index, as NumPy arrays: {image (88, 200, 3) uint8 (the raw,
    possibly augmented frame), attention (88, 200) for hard/soft/dual, speed (1,) float32, command () int64,
    target (4,) float32, and town () int64 (an index into `town_names`) where the files' towns are known}.
    Key k is the sample `k % len` (an EpochSampler key), augmented from k.
    `__getitems__` reads a whole batch at once (the DataLoader's batched fetch) into a `SampleBatch` of the
    same values; `collate` batches either (the loader batch, masks not applied yet)."""

    def __init__(self, index: CILIndex, input: Input = "raw", attention: AttentionMaps | None = None,
                 augment: Photometric | None = None, file_town: Sequence[str | None] | None = None) -> None:
        """file_town: the town of each of the index's files (gazeattn.data.cil_hdf5.file_towns); samples carry
        a town only when every file has one."""
        if input in ATTENTION_INPUTS and attention is None:
            raise ValueError(f"input: {input!r} needs attention maps")
        self.index, self.input = index, input
        self.frames, self.attention, self.augment = CILFrames(index), attention, augment
        self.items = np.flatnonzero(index.valid)
        known = file_town is not None and len(file_town) > 0 and all(t is not None for t in file_town)
        self.town_names: list[str] = sorted(set(file_town)) if known else []
        self.town = (np.array([self.town_names.index(t) for t in file_town], np.int64)[index.file]
                     if known else None)  # (N,) town of every index row

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, k: int) -> dict[str, np.ndarray]:
        i = int(self.items[k % len(self.items)])
        rgb = self.frames.rgb(i)
        if self.augment is not None:
            rgb = self.augment(rgb, k)
        sample = {"image": rgb, "speed": self.index.speed[i : i + 1], "command": self.index.command[i],
                  "target": self.index.target[i]}
        if self.town is not None:
            sample["town"] = self.town[i]
        if self.input in ATTENTION_INPUTS:
            sample["attention"] = self.attention.get(i)
        return sample

    def __getitems__(self, ks: Sequence[int]) -> SampleBatch:
        """Samples `ks` as one batch, the values of `[self[k] for k in ks]`: rows read in file order, one
        pread each where they are plain bytes (gazeattn.data.cil_hdf5.H5Handles.read_rows)."""
        items = self.items[np.asarray(ks, dtype=np.int64) % len(self.items)]
        images = self.frames.rgb_batch(items)
        if self.augment is not None:
            for j, (image, k) in enumerate(zip(images, ks, strict=True)):
                images[j] = self.augment(image, k)
        arrays = {"image": images, "speed": self.index.speed[items].reshape(-1, 1), "command": self.index.command[items],
                  "target": self.index.target[items]}
        if self.town is not None:
            arrays["town"] = self.town[items]
        if self.input in ATTENTION_INPUTS:
            arrays["attention"] = self.attention.batch(items)
        return SampleBatch(arrays)

    def collate(self, samples: Sequence[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
        """The loader batch (`gazeattn.data.driving_batch.collate`): uint8 frames, and the attention maps where
        the input masks with them; `DrivingDataModule.on_after_batch_transfer` makes the agents' batch."""
        return collate(samples)


class DrivingDataModule(ResumableTraining, LightningDataModule):
    """CoRL2017 driving data for the agents. Validation is a folder (`val_split`; by default the test split, which
    the paper validates on) or, with `val_files`, the training split's last files held out of training, so that
    lengths, schedules and weights are chosen without reading the test split."""

    def __init__(
        self,
        root: str,
        input: Input = "raw",
        lam: float = 0.5,
        attention_root: str | None = None,
        train_split: str = "SeqTrain",
        val_split: str = "SeqVal",
        test_split: str = "SeqVal",
        batch_size: int = 120,
        num_workers: int = 2,
        speed_factor: float = 25.0,
        augment: bool = False,
        convert_on: ConvertOn = "auto",
        towns: dict[str, str] | None = None,
        train_files: int | None = None,
        val_files: int = 0,
    ) -> None:
        """root: the folder holding the splits; attention_root: the sidecars (default `<root>/attention`);
        convert_on: where frames are converted to float and masked (device, loader, or auto: by the device);
        towns: {file-name pattern: town} of the evaluation files, for per-town test errors (default: the files'
        `town` attribute, which the synthetic world writes; the released CoRL2017 files have none);
        train_files: train on the training split's first N files only (in their sorted order, so a smaller
        set is a subset of a larger one; default: all), the val and test splits whole (the study's sizes);
        val_files: validate on the training split's last N files (in their sorted order), held out of training
        whatever train_files says (`val_split` is then unused); 0: validate on `val_split`."""
        super().__init__()
        check_input(input)
        if convert_on not in ("auto", "device", "loader"):
            raise ValueError(f"convert_on: expected auto, device or loader, got {convert_on!r}")
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lam: the soft mask's brightness factor must be in [0, 1], got {lam}")
        if batch_size < 1 or num_workers < 0:
            raise ValueError(f"batch_size >= 1 and num_workers >= 0 expected, got {batch_size}, {num_workers}")
        if train_files is not None and train_files < 1:
            raise ValueError(f"train_files: expected >= 1 or null (all the files), got {train_files}")
        if val_files < 0:
            raise ValueError(f"val_files: expected >= 0 (0: validate on val_split), got {val_files}")
        self.save_hyperparameters()
        self.root = Path(root)
        self.attention_root = Path(attention_root) if attention_root else self.root / "attention"
        self.datasets: dict[str, DrivingDataset] = {}
        self._mean_map: np.ndarray | None = None  # G, read once
        self._mean_map_tensors: dict[str, torch.Tensor] = {}  # G on each device batches went to

    def mean_map(self) -> np.ndarray:
        """The baseline map G (88, 200) float32 stored beside the sidecars, read once."""
        if self._mean_map is None:
            self._mean_map = read_mean_map(self.attention_root)
        return self._mean_map

    def _mean_map_on(self, device: torch.device) -> torch.Tensor:
        """G as a tensor on `device`, moved there once."""
        if str(device) not in self._mean_map_tensors:
            self._mean_map_tensors[str(device)] = torch.from_numpy(self.mean_map()).to(device)
        return self._mean_map_tensors[str(device)]

    def dataset(self, split: str, train: bool = False, held_out: bool = False) -> DrivingDataset:
        """The dataset of one split folder with this module's input, masks and (for training) augmentation;
        `held_out`: the training split's last `val_files` files (the carved validation set)."""
        hp = self.hparams
        carved = hp.val_files if split == hp.train_split else 0  # the held-out files are never trained on
        index = index_split(self.root / split, speed_factor=hp.speed_factor,
                            first_files=hp.train_files if train else None, hold_out=carved, held_out=held_out)
        attention = AttentionMaps(index, self.attention_root, split) if hp.input in ATTENTION_INPUTS else None
        if hp.input == "baseline":
            self.mean_map()  # read (and checked) at setup, before any batch
        augment = Photometric(seed=run_seed()) if train and hp.augment else None
        towns = None if train else file_towns(index.files, hp.towns)
        return DrivingDataset(index, hp.input, attention, augment, towns)

    def train_frames(self) -> int | None:
        """The frames the set-up training split samples (its valid rows), None before `setup("fit")`."""
        return len(self.datasets["train"]) if "train" in self.datasets else None

    def town_names(self, name: str = "test") -> list[str]:
        """The towns of a set-up dataset ("val", "test") whose samples carry `town` (an index into this list)."""
        return self.datasets[name].town_names if name in self.datasets else []

    def setup(self, stage: str) -> None:
        """Index the splits the stage needs (fit: train and val; validate: val; test: test)."""
        hp = self.hparams
        val = (hp.train_split, False, True) if hp.val_files else (hp.val_split, False, False)
        wanted = {"fit": [("train", (hp.train_split, True, False)), ("val", val)],
                  "validate": [("val", val)], "test": [("test", (hp.test_split, False, False))]}
        for name, (split, train, held_out) in wanted.get(stage, []):
            if name not in self.datasets:
                self.datasets[name] = self.dataset(split, train, held_out)

    def converts_in_loader(self) -> bool:
        """Whether the loaders deliver the agents' batches (else uint8 ones, converted after the transfer).
        `auto`: in the loader when a CPU trainer leaves the workers a core of their own (fewer intra-op threads
        than cores: the demo's one thread, where the workers convert in parallel, 6% faster end to end); else
        after the transfer: on an accelerator, and on a CPU whose cores the training threads all use (float
        batches are 4x the bytes to write: a paper-width raw step took 337 ms there, 376 ms converting in
        the workers)."""
        mode = self.hparams.convert_on
        if mode == "auto":
            if self.trainer is None:
                return True
            return self.trainer.strategy.root_device.type == "cpu" and torch.get_num_threads() < available_cores()
        return mode == "loader"

    def _loader(self, name: str, shuffle: bool) -> DataLoader:
        hp, dataset = self.hparams, self.datasets[name]
        sampler = self.train_sampler(len(dataset), hp.batch_size, keys=True) if shuffle else None  # resumable order
        mean_map = self.mean_map() if hp.input == "baseline" else None
        collate_fn = ModelBatchCollate(hp.input, hp.lam, mean_map) if self.converts_in_loader() else dataset.collate
        workers = loader_workers(hp.num_workers)
        return DataLoader(dataset, batch_size=hp.batch_size, sampler=sampler, num_workers=workers,
                          worker_init_fn=DieWithLoader() if workers else None,
                          persistent_workers=workers > 0, collate_fn=collate_fn)

    def on_after_batch_transfer(self, batch: dict[str, torch.Tensor], dataloader_idx: int) -> dict[str, torch.Tensor]:
        """The agents' batch, on the device: frames to float in [0, 1], masked as `input` says (batches the
        loader made already, `convert_on: loader`, pass as they are)."""
        if batch["image"].dtype != torch.uint8:
            return batch
        hp = self.hparams
        mean_map = self._mean_map_on(batch["image"].device) if hp.input == "baseline" else None
        return to_model_batch(batch, hp.input, hp.lam, mean_map)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)

