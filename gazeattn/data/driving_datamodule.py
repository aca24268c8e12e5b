"""DrivingDataModule: CoRL2017 frames for the agents, raw or masked with the precomputed attention maps.

`input` picks what the agent sees (the paper's five agents): `raw`; `hard` (I * F), `soft`
(lam * I + (1 - lam) * I * F), `baseline` (I * G, G the gaze training set's mean fixation map), all by
`gazeattn.masks`; `dual` gives both `image` (raw) and `image_masked` (hard). The attention sidecars
(docs/attention.md) are read lazily like the frames. Batches follow docs/design.md (driving batch).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import torch
from lightning.pytorch import LightningDataModule
from torch.utils.data import DataLoader, Dataset, get_worker_info

from gazeattn import masks
from gazeattn.data.cil_hdf5 import CILFrames, CILIndex, H5Handles, index_split, open_h5
from gazeattn.data.resumable import ResumableTraining, run_seed
from gazeattn.errors import DataError

Input = Literal["raw", "hard", "soft", "baseline", "dual"]
MAP_SHAPE = (88, 200)
MEAN_MAP_FILE = "mean_map.h5"


def sidecar_path(attention_root: str | os.PathLike, split: str, source: Path) -> Path:
    """The attention sidecar of a source file: `<attention_root>/<split>/<source name>`."""
    return Path(attention_root) / split / source.name


def read_mean_map(attention_root: str | os.PathLike) -> np.ndarray:
    """The baseline map G (88, 200) float32 stored beside the sidecars (`mean_map.h5`, dataset `mean_map`)."""
    path = Path(attention_root) / MEAN_MAP_FILE
    if not path.is_file():
        raise DataError(path, "mean fixation map missing (written by `gazeattn predict` with the attention writer)")
    with open_h5(path) as f:
        if "mean_map" not in f or f["mean_map"].shape != MAP_SHAPE:
            got = f["mean_map"].shape if "mean_map" in f else "no 'mean_map' dataset"
            raise DataError(path, f"'mean_map' must be float (88, 200), got {got}")
        return np.asarray(f["mean_map"][()], dtype=np.float32)


class AttentionMaps:
    """Lazy reads of the attention sidecars of an index: `get(i)` -> (88, 200) uint8 or float16."""

    def __init__(self, index: CILIndex, attention_root: str | os.PathLike, split: str) -> None:
        self.index = index
        self.paths = [sidecar_path(attention_root, split, p) for p in index.files]
        missing = [p for p in self.paths if not p.is_file()]
        if missing:
            raise DataError(
                missing[0], f"attention maps missing for {len(missing)} of {len(self.paths)} files "
                "(run `gazeattn predict --config configs/agents/attention.yaml`)"
            )
        dtypes = []
        for path, rows in zip(self.paths, index.rows, strict=True):
            with open_h5(path) as f:
                shape = f["attention"].shape if "attention" in f else None
                dtypes.append(f["attention"].dtype if shape else None)
            if shape != (rows, *MAP_SHAPE):
                raise DataError(path, f"'attention' must be ({rows}, 88, 200), got {shape or 'no such dataset'}")
        self.dtype = np.result_type(*dtypes)  # of a batch: holds every file's values exactly
        self.handles = H5Handles()

    def get(self, i: int) -> np.ndarray:
        """Attention map of index row i, (88, 200)."""
        path = self.paths[self.index.file[i]]
        try:
            return self.handles.dataset(path, "attention")[int(self.index.row[i])]
        except OSError as err:
            raise DataError(path, f"'attention' row {int(self.index.row[i])} unreadable ({err})") from None

    def batch(self, indices: np.ndarray) -> np.ndarray:
        """Attention maps of index rows `indices`, (B, 88, 200) in that order (the values of `get(i)`)."""
        out = np.empty((len(indices), *MAP_SHAPE), self.dtype)
        return self.handles.read_rows(self.paths, "attention", self.index.file[indices], self.index.row[indices], out)


SCALE = np.float32(1.0 / 255.0)  # uint8 frames to [0, 1]


class Photometric:
    """CIL-style photometric augmentation of an (H, W, 3) uint8 frame: brightness, contrast, blur, noise.

    The draws of a frame come from (seed, key), the key its EpochSampler key (`epoch * n + index`): the same
    whatever ran before, in any worker, so a resumed fit augments as the uninterrupted one.
    """

    def __init__(self, p: float = 0.5, brightness: float = 0.2, contrast: float = 0.3, blur: float = 1.5,
                 noise: float = 0.03, seed: int = 0) -> None:
        self.p, self.brightness, self.contrast, self.blur, self.noise = p, brightness, contrast, blur, noise
        self.seed = seed

    def __call__(self, rgb: np.ndarray, key: int) -> np.ndarray:
        """Augmented copy of an (H, W, 3) uint8 frame, drawn from (seed, key); float32 and in place throughout."""
        rng = np.random.default_rng([self.seed % 2**64, int(key)])
        img = np.multiply(rgb, SCALE, dtype=np.float32)
        if rng.random() < self.p:
            img += np.float32(rng.uniform(-self.brightness, self.brightness))
        if rng.random() < self.p:
            mean, gain = img.mean(), np.float32(rng.uniform(1 - self.contrast, 1 + self.contrast))
            img -= mean
            img *= gain
            img += mean
        if rng.random() < self.p:
            img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.1, self.blur))
        if rng.random() < self.p:
            noise = rng.standard_normal(img.shape, dtype=np.float32)
            noise *= np.float32(self.noise)
            img += noise
        img *= np.float32(255.0)
        np.clip(np.rint(img, out=img), 0, 255, out=img)
        return img.astype(np.uint8)


CHUNK = 2  # frames converted and masked together: with their temporaries they stay in the L2 cache


def _chunks(n: int, size: int = CHUNK) -> list[tuple[int, int]]:
    return [(start, min(start + size, n)) for start in range(0, n, size)]


class FloatBatch:
    """A float32 batch array (B, ...) filled a few rows at a time: compute rows [a, b) into `rows(a, b)`,
    then `done(a, b)`; `tensor()` is the batch.

    In a DataLoader worker the rows are computed in a small buffer and written with pwrite into a memfd,
    which the training process maps without another copy. torch's own shared memory (what default_collate
    uses) is zero-filled and then faulted in here page by page before it is written: ~20% more CPU for a dual
    batch (benchmarks/bench_driving_loader.py). Outside workers (or without memfd) rows are computed in place.
    """

    def __init__(self, shape: tuple[int, ...]) -> None:
        self._fd = None
        self._row_bytes = int(np.prod(shape[1:])) * 4
        nbytes = self._row_bytes * shape[0]
        if get_worker_info() is None or nbytes == 0:
            self._tensor = torch.empty(shape, dtype=torch.float32)
        elif hasattr(os, "memfd_create") and hasattr(torch.UntypedStorage, "_new_shared_fd_cpu"):
            fd = os.memfd_create("gazeattn-batch", os.MFD_CLOEXEC)
            try:
                os.ftruncate(fd, nbytes)
                storage = torch.UntypedStorage._new_shared_fd_cpu(fd, nbytes)  # maps a dup of fd, kept with it
            finally:
                os.close(fd)
            self._fd = storage._share_fd_cpu_()[0]
            self._tensor = torch.empty(0, dtype=torch.float32).set_(storage).view(shape)  # never touched here
            self._buffer = np.empty((CHUNK, *shape[1:]), np.float32)
        else:
            like = torch.empty(0, dtype=torch.float32)
            self._tensor = like.new(like._typed_storage()._new_shared(int(np.prod(shape)))).view(shape)
        if self._fd is None:
            self._array = self._tensor.numpy()

    def rows(self, a: int, b: int) -> np.ndarray:
        """Where to compute rows [a, b) (at most CHUNK rows)."""
        return self._array[a:b] if self._fd is None else self._buffer[: b - a]

    def done(self, a: int, b: int) -> None:
        """Rows [a, b) are computed."""
        if self._fd is not None:
            rows = self._buffer[: b - a]
            if os.pwrite(self._fd, rows, a * self._row_bytes) != rows.nbytes:
                raise OSError(f"short write of batch rows {a}..{b} to shared memory")

    def tensor(self) -> torch.Tensor:
        """The batch, (B, ...) float32."""
        return self._tensor


class SampleBatch(Sequence):
    """The samples of one batch as stacked NumPy arrays {key: (B, ...)}, what `DrivingDataset.__getitems__`
    returns: a sequence of sample dicts (views) for any collate; `collate` takes the arrays as they are."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.arrays = arrays

    @classmethod
    def stack(cls, samples: Sequence[dict[str, np.ndarray]]) -> SampleBatch:
        """The batch of a list of samples (np.stack per key)."""
        return samples if isinstance(samples, cls) else cls({k: np.stack([s[k] for s in samples]) for k in samples[0]})

    def __len__(self) -> int:
        return len(next(iter(self.arrays.values())))

    def __getitem__(self, j: int) -> dict[str, np.ndarray]:
        return {k: v[j] for k, v in self.arrays.items()}


def collate(samples: Sequence[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    """Batch NumPy samples (a list, or a `SampleBatch`); (H, W, 3) uint8 images become (B, 3, H, W) float32
    in [0, 1] (channels-last strides).

    In the workers, with NumPy, a few images at a time into a `FloatBatch`: this keeps the conversion out of
    the training process, and torch.stack of uint8 was ~20x slower here than np.stack
    (benchmarks/bench_driving_loader.py). The (B, 3, H, W) tensor is a view of (B, H, W, 3) memory, which
    convolutions take as it is.
    """
    stacked = samples.arrays if isinstance(samples, SampleBatch) else None
    batch = {}
    for key, first in samples[0].items():
        if first.dtype == np.uint8 and first.ndim == 3:
            out = FloatBatch((len(samples), *first.shape))
            spans = _chunks(len(samples)) if stacked is not None else _chunks(len(samples), 1)
            for a, b in spans:
                images = stacked[key][a:b] if stacked is not None else samples[a][key][None]
                np.multiply(images, SCALE, out=out.rows(a, b), dtype=np.float32)
                out.done(a, b)
            batch[key] = out.tensor().permute(0, 3, 1, 2)
        else:
            batch[key] = torch.from_numpy(stacked[key] if stacked is not None else np.stack([s[key] for s in samples]))
    return batch


class DrivingDataset(Dataset):
    """Driving samples of the valid rows of an index, as NumPy arrays: {image (88, 200, 3) uint8 (the raw,
    possibly augmented frame), attention (88, 200) for hard/soft/dual, speed (1,) float32, command () int64,
    target (4,) float32}. Key k is the sample `k % len` (an EpochSampler key), augmented from k.
    `__getitems__` reads a whole batch at once (the DataLoader's batched fetch) into a `SampleBatch` of the
    same values; `collate` batches either and applies the input's mask to the whole batch at once."""

    def __init__(self, index: CILIndex, input: Input = "raw", lam: float = 0.5,
                 attention: AttentionMaps | None = None, mean_map: np.ndarray | None = None,
                 augment: Photometric | None = None) -> None:
        if input in ("hard", "soft", "dual") and attention is None:
            raise ValueError(f"input: {input!r} needs attention maps")
        if input == "baseline" and mean_map is None:
            raise ValueError("input: 'baseline' needs the mean fixation map")
        self.index, self.input, self.lam = index, input, lam
        self.frames, self.attention, self.mean_map, self.augment = CILFrames(index), attention, mean_map, augment
        self.items = np.flatnonzero(index.valid)

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, k: int) -> dict[str, np.ndarray]:
        i = int(self.items[k % len(self.items)])
        rgb = self.frames.rgb(i)
        if self.augment is not None:
            rgb = self.augment(rgb, k)
        sample = {"image": rgb, "speed": self.index.speed[i : i + 1], "command": self.index.command[i],
                  "target": self.index.target[i]}
        if self.input in ("hard", "soft", "dual"):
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
        if self.input in ("hard", "soft", "dual"):
            arrays["attention"] = self.attention.batch(items)
        return SampleBatch(arrays)

    def collate(self, samples: Sequence[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
        """The driving batch (docs/design.md): images (B, 3, 88, 200) float in [0, 1], masked as `input` says.

        A few frames at a time: converted to float, then masked in place (dual: into `image_masked`) while
        they are still in the cache; the same values as frame by frame (gazeattn.masks).
        """
        samples = SampleBatch.stack(samples)
        if self.input == "raw":
            return collate(samples)
        arrays = samples.arrays
        images, attention = arrays["image"], arrays.get("attention")
        rest = collate(SampleBatch({k: v for k, v in arrays.items() if k not in ("image", "attention")}))
        raw = FloatBatch(images.shape)
        masked = FloatBatch(images.shape) if self.input == "dual" else raw
        for a, b in _chunks(len(images)):
            frames = raw.rows(a, b)
            np.multiply(images[a:b], SCALE, out=frames, dtype=np.float32)
            out = masked.rows(a, b)
            if self.input == "baseline":
                masks.baseline(frames, self.mean_map, out=out)
            elif self.input == "soft":
                masks.soft(frames, attention[a:b], self.lam, out=out)
            else:
                masks.hard(frames, attention[a:b], out=out)
            raw.done(a, b)
            if masked is not raw:
                masked.done(a, b)
        batch = {"image": raw.tensor().permute(0, 3, 1, 2), **rest}
        if self.input == "dual":
            batch["image_masked"] = masked.tensor().permute(0, 3, 1, 2)
        return batch


class DrivingDataModule(ResumableTraining, LightningDataModule):
    """CoRL2017 driving data for the agents; validation is the test split (the paper evaluates on it)."""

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
    ) -> None:
        """root: the folder holding the splits; attention_root: the sidecars (default `<root>/attention`)."""
        super().__init__()
        if input not in ("raw", "hard", "soft", "baseline", "dual"):
            raise ValueError(f"input: expected raw, hard, soft, baseline or dual, got {input!r}")
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lam: the soft mask's brightness factor must be in [0, 1], got {lam}")
        if batch_size < 1 or num_workers < 0:
            raise ValueError(f"batch_size >= 1 and num_workers >= 0 expected, got {batch_size}, {num_workers}")
        self.save_hyperparameters()
        self.root = Path(root)
        self.attention_root = Path(attention_root) if attention_root else self.root / "attention"
        self.datasets: dict[str, DrivingDataset] = {}

    def dataset(self, split: str, train: bool = False) -> DrivingDataset:
        """The dataset of one split folder with this module's input, masks and (for training) augmentation."""
        hp = self.hparams
        index = index_split(self.root / split, speed_factor=hp.speed_factor)
        attention = AttentionMaps(index, self.attention_root, split) if hp.input in ("hard", "soft", "dual") else None
        mean_map = read_mean_map(self.attention_root) if hp.input == "baseline" else None
        augment = Photometric(seed=run_seed()) if train and hp.augment else None
        return DrivingDataset(index, hp.input, hp.lam, attention, mean_map, augment)

    def setup(self, stage: str) -> None:
        """Index the splits the stage needs (fit: train and val; validate: val; test: test)."""
        hp = self.hparams
        wanted = {"fit": [("train", hp.train_split, True), ("val", hp.val_split, False)],
                  "validate": [("val", hp.val_split, False)], "test": [("test", hp.test_split, False)]}
        for name, split, train in wanted.get(stage, []):
            if name not in self.datasets:
                self.datasets[name] = self.dataset(split, train)

    def _loader(self, name: str, shuffle: bool) -> DataLoader:
        workers, dataset, batch = self.hparams.num_workers, self.datasets[name], self.hparams.batch_size
        sampler = self.train_sampler(len(dataset), batch, keys=True) if shuffle else None  # resumable order
        return DataLoader(dataset, batch_size=batch, sampler=sampler,
                          num_workers=workers, persistent_workers=workers > 0,
                          collate_fn=self.datasets[name].collate)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)

