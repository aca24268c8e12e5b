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

The `gaze` input (the gaze-guided agents of gazeattn.models.gaze_agents) sees the raw frame and the map itself:
`attention` (B, 1, 88, 200) float32, the sidecar map rescaled to [0, 1] by its maximum as the masks read it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, get_args

import numpy as np
import torch
from torch import Tensor

from gazeattn import masks
from gazeattn.data.shared_memory import FloatBatch, shared_tensors

Input = Literal["raw", "hard", "soft", "baseline", "dual", "dual_raw", "gaze"]
INPUTS = get_args(Input)
ATTENTION_INPUTS = ("hard", "soft", "dual", "gaze")  # the inputs that read the predicted attention maps
# the frames left raw; dual_raw: the dual-branch net with the raw frame on both stacks (capacity control); gaze: the
# raw frame beside its map
UNMASKED_INPUTS = ("raw", "dual_raw", "gaze")
SCALE = np.float32(1.0 / 255.0)  # uint8 frames to [0, 1]
IMAGE_KEYS = ("image",)  # (B, H, W, 3) uint8 arrays, delivered as (B, 3, H, W) channels-last views
CHUNK = 2  # frames converted and masked together in the loader: with their temporaries they stay in the L2 cache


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


def unit_maps(attention):
    """Maps (B, H, W) as float32 in [0, 1] rescaled by each one's maximum (a zero map stays zero), NumPy or torch:
    F as `gazeattn.masks` reads it, bit for bit (float32 division of the same values)."""
    if isinstance(attention, np.ndarray):
        maps = attention.astype(np.float32)
        peak = maps.reshape(len(maps), -1).max(axis=1).reshape(-1, 1, 1)
        return np.divide(maps, np.where(peak > 0, peak, np.float32(1)), out=maps)
    maps = attention.to(torch.float32)
    peak = maps.flatten(1).amax(1).reshape(-1, 1, 1)
    return maps / torch.where(peak > 0, peak, torch.ones_like(peak))


def check_input(input: str, attention: object = True, mean_map: object = True) -> None:
    """ValueError unless `input` is one of INPUTS and has what it masks with (attention maps, the mean map G)."""
    if input not in INPUTS:
        raise ValueError(f"input: expected one of {', '.join(INPUTS)}, got {input!r}")
    if input in ATTENTION_INPUTS and attention is None:
        raise ValueError(f"input: {input!r} needs the batch's attention maps")
    if input == "baseline" and mean_map is None:
        raise ValueError("input: 'baseline' needs the mean fixation map")


def mask_frames(input: Input, frames, attention, lam: float, mean_map, out):
    """The masked frames an input sees, written into `out` (the frames themselves for in place): hard (dual's
    second stack too), soft with `lam`, baseline with the mean map G. Float frames in [0, 1], NumPy
    (B, H, W, C) or torch (B, C, H, W) with (B, H, W) maps, by `gazeattn.masks`."""
    if input == "baseline":
        return masks.baseline(frames, mean_map, out=out)
    if input == "soft":
        return masks.soft(frames, attention, lam, out=out)
    if input in ("hard", "dual"):
        return masks.hard(frames, attention, out=out)
    raise ValueError(f"input: {input!r} sees no masked frames")


def to_model_batch(batch: dict[str, Tensor], input: Input = "raw", lam: float = 0.5,
                   mean_map: Tensor | None = None) -> dict[str, Tensor]:
    """The agents' batch (docs/design.md) of a loader batch, on the batch's device: `image` float in [0, 1],
    masked as `input` says (hard, soft with `lam`, baseline with the mean map G (H, W)); `dual` adds the hard
    mask as `image_masked` and keeps `image` raw; `dual_raw` gives the raw frames as both (one tensor); `gaze` the
    raw frames and `attention` (B, 1, H, W) float32 (`unit_maps`). Other inputs use `attention` up. The values are
    those of
    `gazeattn.masks` on the float frames, bit for bit."""
    batch = dict(batch)
    attention = batch.pop("attention", None)
    check_input(input, attention, mean_map)
    frames = frames_to_float(batch["image"])
    if mean_map is not None:
        mean_map = mean_map.to(frames.device)
    if input == "dual":
        batch["image"], batch["image_masked"] = frames, mask_frames(input, frames, attention, lam, mean_map,
                                                                     torch.empty_like(frames))
    elif input == "dual_raw":
        batch["image"] = batch["image_masked"] = frames
    else:
        batch["image"] = frames if input in UNMASKED_INPUTS else mask_frames(input, frames, attention, lam, mean_map,
                                                                            frames)
    if input == "gaze":
        batch["attention"] = unit_maps(attention)[:, None]
    return batch


class ModelBatchCollate:
    """A collate_fn giving the agents' batch from the loader: `to_model_batch(collate(samples))`, bit for bit,
    but computed in the worker, CHUNK frames at a time (converted to float, then masked in place, dual: into
    `image_masked`, while they are still in the cache), with NumPy into `FloatBatch`es; gaze: the maps beside."""

    def __init__(self, input: Input = "raw", lam: float = 0.5, mean_map: np.ndarray | None = None) -> None:
        check_input(input, mean_map=mean_map)
        self.input, self.lam, self.mean_map = input, lam, mean_map

    def __call__(self, samples: Sequence[dict[str, np.ndarray]]) -> dict[str, Tensor]:
        arrays = SampleBatch.stack(samples).arrays
        images, attention = arrays["image"], arrays.get("attention")
        check_input(self.input, attention, self.mean_map)
        rest = {k: v for k, v in arrays.items() if k not in ("image", "attention")}
        if self.input == "gaze":
            rest["attention"] = unit_maps(attention)[:, None]
        rest = collate(SampleBatch(rest))
        raw = FloatBatch(images.shape, CHUNK)
        masked = FloatBatch(images.shape, CHUNK) if self.input == "dual" else raw
        for a, b in [(start, min(start + CHUNK, len(images))) for start in range(0, len(images), CHUNK)]:
            frames = raw.rows(a, b)
            np.multiply(images[a:b], SCALE, out=frames, dtype=np.float32)
            if self.input not in UNMASKED_INPUTS:
                rows = attention[a:b] if attention is not None else None
                mask_frames(self.input, frames, rows, self.lam, self.mean_map, masked.rows(a, b))
            raw.done(a, b)
            if masked is not raw:
                masked.done(a, b)
        batch = {"image": raw.tensor().permute(0, 3, 1, 2), **rest}
        if self.input == "dual":
            batch["image_masked"] = masked.tensor().permute(0, 3, 1, 2)
        elif self.input == "dual_raw":
            batch["image_masked"] = batch["image"]
        return batch
