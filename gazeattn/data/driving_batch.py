"""Driving batches in two steps: what the loader delivers, and what the agents see (docs/design.md).

The workers batch the samples as they are stored: (H, W, 3) uint8 frames become a (B, 3, H, W) uint8 tensor
(channels-last strides) and the attention maps stay (B, 88, 200) uint8 / float16, written into shared memory
once (`collate`). `to_model_batch`, which `DrivingDataModule.on_after_batch_transfer` runs on the training
device, converts the frames to float32 in [0, 1] and applies the input's mask there (`gazeattn.masks`).

Why: a float32 batch is 4x the bytes of its uint8 frames, and putting the bytes into shared memory (kernel
pages allocated, zeroed and freed for every batch) was most of the workers' CPU time; a dual batch (raw and
masked floats) was 8x the bytes of its frames and maps. Delivering the stored bytes is ~2.3x (raw) and ~3.3x
(dual) the samples/s with 2 workers here (benchmarks/bench_driving_loader.py), moves 4x fewer bytes to a
GPU, and leaves the conversion and the masks to the device, where they cost ~1% of a training step.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import get_worker_info

from gazeattn import masks

SCALE = np.float32(1.0 / 255.0)  # uint8 frames to [0, 1]
IMAGE_KEYS = ("image",)  # (B, H, W, 3) uint8 arrays, delivered as (B, 3, H, W) channels-last views


def shared_tensor(array: np.ndarray) -> Tensor:
    """`array` as a tensor. In a DataLoader worker its bytes go with one pwrite into a memfd that the training
    process maps (no copy there): torch's own shared memory (what default_collate uses) is zero-filled and then
    faulted in page by page before it is written. Outside workers (or without memfd) a plain tensor."""
    array = np.ascontiguousarray(array)
    if get_worker_info() is None or array.nbytes == 0:
        return torch.from_numpy(array)
    if not (hasattr(os, "memfd_create") and hasattr(torch.UntypedStorage, "_new_shared_fd_cpu")):
        return torch.from_numpy(array).clone().share_memory_()
    fd = os.memfd_create("gazeattn-batch", os.MFD_CLOEXEC)
    try:
        os.ftruncate(fd, array.nbytes)
        storage = torch.UntypedStorage._new_shared_fd_cpu(fd, array.nbytes)  # maps a dup of fd, kept with it
        if os.pwrite(fd, array, 0) != array.nbytes:
            raise OSError(f"short write of a {array.shape} batch array to shared memory")
    finally:
        os.close(fd)
    dtype = torch.from_numpy(array[:0]).dtype
    return torch.empty(0, dtype=dtype).set_(storage).view(array.shape)  # never touched in this process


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
    batch = {}
    for key, array in SampleBatch.stack(samples).arrays.items():
        tensor = shared_tensor(array)
        batch[key] = tensor.permute(0, 3, 1, 2) if key in IMAGE_KEYS else tensor
    return batch


def frames_to_float(image: Tensor) -> Tensor:
    """(B, 3, H, W) uint8 frames as float32 in [0, 1] (x * float32(1/255)), in the frames' memory format."""
    if image.dtype != torch.uint8:
        raise ValueError(f"image: expected the loader's uint8 frames, got {image.dtype}")
    return image.to(torch.float32).mul_(float(SCALE))


def to_model_batch(batch: dict[str, Tensor], input: str = "raw", lam: float = 0.5,
                   mean_map: Tensor | None = None) -> dict[str, Tensor]:
    """The agents' batch (docs/design.md) of a loader batch, on the batch's device: `image` float in [0, 1],
    masked as `input` says (hard, soft with `lam`, baseline with the mean map G (H, W)); `dual` adds the hard
    mask as `image_masked` and keeps `image` raw. `attention` is used up. The values are those of
    `gazeattn.masks` on the float frames, bit for bit."""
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
    elif input == "dual":
        batch["image"], batch["image_masked"] = frames, masks.hard(frames, attention, out=torch.empty_like(frames))
    else:
        raise ValueError(f"input: expected raw, hard, soft, baseline or dual, got {input!r}")
    return batch
