"""Tiny gaze batches and a DataModule of them, for the gaze model and SaliencyTask tests.

Each sample has a bright blob in its frames where its target Gaussian sits, so models can learn it.
"""

from __future__ import annotations

import torch
from lightning.pytorch import LightningDataModule
from torch.utils.data import DataLoader

DEMO = {"frames": 4, "coarse_size": 32, "full_size": 64, "crop_size": 32, "width": 0.125}


def _gaussian(size: int, cx: torch.Tensor, cy: torch.Tensor, sigma: float) -> torch.Tensor:
    """(B,) centres in pixels -> (B, size, size) Gaussians with peak 1."""
    t = torch.arange(size, dtype=torch.float32) + 0.5
    return torch.exp(
        -((t[None, None, :] - cx[:, None, None]) ** 2 + (t[None, :, None] - cy[:, None, None]) ** 2)
        / (2 * sigma**2)
    )


def make_batch(
    batch_size: int = 4,
    frames: int = 4,
    coarse_size: int = 32,
    full_size: int = 64,
    crop_size: int = 32,
    seed: int = 0,
    command: list[int] | None = None,
) -> dict[str, torch.Tensor]:
    """A gaze batch with every key of docs/design.md; targets sum to 1, crops are the centre crop."""
    g = torch.Generator().manual_seed(seed)
    cx = torch.rand(batch_size, generator=g) * full_size * 0.8 + full_size * 0.1
    cy = torch.rand(batch_size, generator=g) * full_size * 0.8 + full_size * 0.1
    blob = _gaussian(full_size, cx, cy, full_size / 10)
    target = blob / blob.sum(dim=(1, 2), keepdim=True)
    noise = 0.1 * torch.rand(batch_size, 3, frames, full_size, full_size, generator=g)
    rgb = (noise + 0.8 * blob[:, None, None]).clamp(0, 1)
    flow = 0.1 * torch.randn(batch_size, 2, frames, full_size, full_size, generator=g) + blob[:, None, None]
    lo = (full_size - crop_size) // 2
    sl = slice(lo, lo + crop_size)
    crop_t = target[:, sl, sl]
    fixations = torch.zeros(batch_size, full_size, full_size, dtype=torch.bool)
    fixations[torch.arange(batch_size), cy.long(), cx.long()] = True
    batch: dict[str, torch.Tensor] = {
        "target": target,
        "target_crop": crop_t / crop_t.sum(dim=(1, 2), keepdim=True).clamp_min(1e-12),
        "fixations": fixations,
        "command": torch.tensor(command) if command is not None else torch.arange(batch_size) % 5,
        "driving": torch.arange(batch_size) % 2 == 0,
    }
    for name, clip in (("rgb", rgb), ("flow", flow)):
        b, c, t, h, w = clip.shape
        coarse = torch.nn.functional.interpolate(
            clip.reshape(b, c * t, h, w),
            size=(coarse_size, coarse_size),
            mode="bilinear",
            align_corners=False,
        )
        batch[f"{name}_coarse"] = coarse.reshape(b, c, t, coarse_size, coarse_size)
        batch[f"{name}_crop"] = clip[..., sl, sl].contiguous()
        batch[f"{name}_last"] = clip[:, :, -1].contiguous()
    return batch


class _Samples(torch.utils.data.Dataset):
    def __init__(self, batch: dict[str, torch.Tensor]):
        self.batch = batch

    def __len__(self) -> int:
        return len(self.batch["target"])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[i] for k, v in self.batch.items()}


class TinyGazeDataModule(LightningDataModule):
    """`samples` synthetic samples (make_batch) for train, val and test alike; mean_map() is their mean target."""

    def __init__(
        self,
        samples: int = 8,
        batch_size: int = 4,
        frames: int = 4,
        coarse_size: int = 32,
        full_size: int = 64,
        crop_size: int = 32,
        seed: int = 0,
    ):
        super().__init__()
        self.batch_size = batch_size
        self.data = make_batch(samples, frames, coarse_size, full_size, crop_size, seed)

    def mean_map(self) -> torch.Tensor:
        """(Hf, Wf) mean of the targets, sum 1."""
        mean = self.data["target"].mean(dim=0)
        return mean / mean.sum()

    def _loader(self, shuffle: bool) -> DataLoader:
        return DataLoader(_Samples(self.data), batch_size=self.batch_size, shuffle=shuffle)

    def train_dataloader(self) -> DataLoader:
        return self._loader(True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(False)

    def test_dataloader(self) -> DataLoader:
        return self._loader(False)
