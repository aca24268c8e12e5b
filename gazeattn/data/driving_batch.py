"""Driving batches: what the loader delivers, and what the agents see (docs/design.md).

Two places to turn stored frames into the agents' batch (float32 in [0, 1], masked as the input says;
`DrivingDataModule(convert_on=...)`, by default the first on an accelerator and the second on a CPU):

- on the device: the workers batch the samples as stored (`collate`: (B, 3, H, W) uint8 frames with
  channels-last strides, the (B, 88, 200) uint8 / float16 maps), written into one shared memory file, and
  `to_model_batch` converts and masks them after the transfer to the training device. A float32 batch is
  4x the bytes of its frames (a dual one 8x), and putting bytes into shared memory (kernel pages allocated,
  zeroed, freed for every batch) was most of the workers' CPU time: the loader delivers ~3x (raw) and ~5x
  (dual) the samples/s of the other way with 2 workers here, and sends 4x fewer bytes to a GPU.
- in the loader (`ModelBatchCollate`): on a CPU the conversion would run in the training process, cold in
  the cache (~5 ms for a demo batch of 64: +6% on a 1/8-width raw demo run here, end to end), while a worker
  has time to spare; there it is done a few frames at a time with NumPy, in the cache, straight into
  shared memory.

Both give the same values, bit for bit (tests/test_driving_datamodule.py; benchmarks/bench_driving_loader.py).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Literal, get_args

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import get_worker_info

from gazeattn import masks

Input = Literal["raw", "hard", "soft", "baseline", "dual"]
INPUTS = get_args(Input)
SCALE = np.float32(1.0 / 255.0)  # uint8 frames to [0, 1]
IMAGE_KEYS = ("image",)  # (B, H, W, 3) uint8 arrays, delivered as (B, 3, H, W) channels-last views
CHUNK = 2  # frames converted and masked together in the loader: with their temporaries they stay in the L2 cache
ALIGN = 64  # byte alignment of each array in a batch's shared memory


def _memfd_storage(nbytes: int) -> tuple[torch.UntypedStorage, int] | None:
    """(storage, fd): a shared-memory file of nbytes (> 0) as a torch storage that crosses to other processes by
    its file descriptor, and that descriptor, to pwrite into (owned by the storage); None without memfd."""
    if not (hasattr(os, "memfd_create") and hasattr(torch.UntypedStorage, "_new_shared_fd_cpu")):
        return None
    fd = os.memfd_create("gazeattn-batch", os.MFD_CLOEXEC)
    try:
        os.ftruncate(fd, nbytes)
        storage = torch.UntypedStorage._new_shared_fd_cpu(fd, nbytes)  # maps a dup of fd, kept with it
    finally:
        os.close(fd)
    return storage, storage._share_fd_cpu_()[0]


def shared_tensors(arrays: dict[str, np.ndarray]) -> dict[str, Tensor]:
    """The arrays as tensors. In a DataLoader worker all of them go into one memfd (one pwrite each) that the
    training process maps without a copy, as views of one storage: one file descriptor crosses per batch
    (torch's pickler sends a shared storage once), not one per key, and torch's own shared memory (what
    default_collate uses) would be zero-filled and faulted in page by page before being written. Outside
    workers plain tensors of the arrays (without memfd, torch's shared memory)."""
    arrays = {key: np.ascontiguousarray(a) for key, a in arrays.items()}
    if get_worker_info() is None:
        return {key: torch.from_numpy(a) for key, a in arrays.items()}
    offsets, nbytes = {}, 0
    for key, a in arrays.items():
        offsets[key] = nbytes
        nbytes += -(-a.nbytes // ALIGN) * ALIGN
    shared = _memfd_storage(max(nbytes, 1))
    if shared is None:
        return {key: torch.from_numpy(a).clone().share_memory_() for key, a in arrays.items()}
    storage, fd = shared
    out = {}
    for key, a in arrays.items():  # views of the one storage, never touched in this process
        if a.nbytes and os.pwrite(fd, a, offsets[key]) != a.nbytes:
            raise OSError(f"short write of batch array {key!r} {a.shape} to shared memory")
        view, itemsize = torch.empty(0, dtype=torch.from_numpy(a[:0]).dtype), a.dtype.itemsize
        strides = [st // itemsize for st in a.strides]
        out[key] = view.set_(storage, offsets[key] // itemsize, a.shape, strides) if a.nbytes else view.view(a.shape)
    return out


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


def collate(samples: Sequence[dict[str, np.ndarray]]) -> dict[str, Tensor]:
    """The loader batch of NumPy samples (a list, or a `SampleBatch`): every key stacked, in shared memory in a
    worker; `image` (B, H, W, 3) uint8 as its (B, 3, H, W) view. np.stack, since torch.stack of uint8 frames was
    ~20x slower here."""
    tensors = shared_tensors(SampleBatch.stack(samples).arrays)
    return {key: t.permute(0, 3, 1, 2) if key in IMAGE_KEYS else t for key, t in tensors.items()}


def frames_to_float(image: Tensor) -> Tensor:
    """(B, 3, H, W) uint8 frames as float32 in [0, 1] (x * float32(1/255)), in the frames' memory format."""
    if image.dtype != torch.uint8:
        raise ValueError(f"image: expected the loader's uint8 frames, got {image.dtype}")
    return image.to(torch.float32).mul_(float(SCALE))


def to_model_batch(batch: dict[str, Tensor], input: Input = "raw", lam: float = 0.5,
                   mean_map: Tensor | None = None) -> dict[str, Tensor]:
    """The agents' batch (docs/design.md) of a loader batch, on the batch's device: `image` float in [0, 1],
    masked as `input` says (hard, soft with `lam`, baseline with the mean map G (H, W)); `dual` adds the hard
    mask as `image_masked` and keeps `image` raw. `attention` is used up. The values are those of
    `gazeattn.masks` on the float frames, bit for bit."""
    if input not in INPUTS:
        raise ValueError(f"input: expected raw, hard, soft, baseline or dual, got {input!r}")
    batch = dict(batch)
    attention = batch.pop("attention", None)
    if input in ("hard", "soft", "dual") and attention is None:
        raise ValueError(f"input: {input!r} needs the batch's attention maps")
    if input == "baseline" and mean_map is None:
        raise ValueError("input: 'baseline' needs the mean fixation map")
    frames = frames_to_float(batch["image"])
    if input == "raw":
        batch["image"] = frames
    elif input == "baseline":
        batch["image"] = masks.baseline(frames, mean_map.to(frames.device), out=frames)
    elif input == "soft":
        batch["image"] = masks.soft(frames, attention, lam, out=frames)
    elif input == "hard":
        batch["image"] = masks.hard(frames, attention, out=frames)
    else:  # dual
        batch["image"], batch["image_masked"] = frames, masks.hard(frames, attention, out=torch.empty_like(frames))
    return batch


class FloatBatch:
    """A float32 batch array (B, ...) filled a few rows at a time: compute rows [a, b) into `rows(a, b)`,
    then `done(a, b)`; `tensor()` is the batch.

    In a DataLoader worker the rows are computed in a small buffer and written with pwrite into a memfd (as
    `shared_tensor`), which the training process maps without another copy. Outside workers (or without
    memfd) rows are computed in place.
    """

    def __init__(self, shape: tuple[int, ...]) -> None:
        self._fd = None
        self._row_bytes = int(np.prod(shape[1:])) * 4
        nbytes = self._row_bytes * shape[0]
        shared = _memfd_storage(nbytes) if get_worker_info() is not None and nbytes > 0 else None
        if shared is not None:
            storage, self._fd = shared
            self._tensor = torch.empty(0, dtype=torch.float32).set_(storage).view(shape)  # never touched here
            self._buffer = np.empty((CHUNK, *shape[1:]), np.float32)
        else:  # outside workers (or without memfd: torch's shared memory, as pickling would move it there)
            self._tensor = torch.empty(shape, dtype=torch.float32)
            if get_worker_info() is not None:
                self._tensor.share_memory_()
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


class ModelBatchCollate:
    """A collate_fn giving the agents' batch from the loader: `to_model_batch(collate(samples))`, bit for bit,
    but computed in the worker, CHUNK frames at a time (converted to float, then masked in place, dual: into
    `image_masked`, while they are still in the cache), with NumPy into `FloatBatch`es."""

    def __init__(self, input: Input = "raw", lam: float = 0.5, mean_map: np.ndarray | None = None) -> None:
        if input not in INPUTS:
            raise ValueError(f"input: expected raw, hard, soft, baseline or dual, got {input!r}")
        if input == "baseline" and mean_map is None:
            raise ValueError("input: 'baseline' needs the mean fixation map")
        self.input, self.lam, self.mean_map = input, lam, mean_map

    def __call__(self, samples: Sequence[dict[str, np.ndarray]]) -> dict[str, Tensor]:
        arrays = SampleBatch.stack(samples).arrays
        images, attention = arrays["image"], arrays.get("attention")
        if self.input in ("hard", "soft", "dual") and attention is None:
            raise ValueError(f"input: {self.input!r} needs the samples' attention maps")
        rest = collate(SampleBatch({k: v for k, v in arrays.items() if k not in ("image", "attention")}))
        raw = FloatBatch(images.shape)
        masked = FloatBatch(images.shape) if self.input == "dual" else raw
        for a, b in [(start, min(start + CHUNK, len(images))) for start in range(0, len(images), CHUNK)]:
            frames = raw.rows(a, b)
            np.multiply(images[a:b], SCALE, out=frames, dtype=np.float32)
            out = masked.rows(a, b)
            if self.input == "baseline":
                masks.baseline(frames, self.mean_map, out=out)
            elif self.input == "soft":
                masks.soft(frames, attention[a:b], self.lam, out=out)
            elif self.input != "raw":
                masks.hard(frames, attention[a:b], out=out)
            raw.done(a, b)
            if masked is not raw:
                masked.done(a, b)
        batch = {"image": raw.tensor().permute(0, 3, 1, 2), **rest}
        if self.input == "dual":
            batch["image_masked"] = masked.tensor().permute(0, 3, 1, 2)
        return batch
