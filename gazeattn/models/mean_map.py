"""The mean fixation map baseline G: the training set's mean map, predicted for every frame (no training)."""

from __future__ import annotations

from collections.abc import Mapping

import torch

from gazeattn.models.gaze_model import GazeModel


def check_mean_map(mean: torch.Tensor, size: int) -> torch.Tensor:
    """The mean map as a float (size, size) tensor; ValueError naming `mean_map` if its shape or values are off."""
    mean = torch.as_tensor(mean, dtype=torch.float32)
    if mean.shape != (size, size):
        raise ValueError(
            f"mean_map: expected a ({size}, {size}) map for full_size {size}, got {tuple(mean.shape)}"
        )
    if not bool(torch.isfinite(mean).all()) or bool((mean < 0).any()) or float(mean.sum()) <= 0:
        raise ValueError("mean_map: expected finite non-negative values with a positive sum")
    return mean


class MeanMap(GazeModel):
    """Predicts G, the mean training fixation map, for every sample: {"full": (B, Hf, Wf)}.

    G is a buffer (saved in checkpoints); SaliencyTask sets it from the DataModule's `mean_map()`.
    """

    def __init__(self, full_size: int = 448):
        super().__init__()
        self.full_size = full_size
        self.register_buffer("mean", torch.full((full_size, full_size), 1.0 / full_size**2))

    def set_mean_map(self, mean: torch.Tensor) -> None:
        """Use `mean` (Hf, Wf) as the prediction (normalised to sum 1)."""
        mean = check_mean_map(mean, self.full_size)
        self.mean.copy_(mean / mean.sum())

    def forward(self, batch: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Batch dict -> {"full": (B, Hf, Wf)}, G for every sample (B from `command`)."""
        size = batch["command"].shape[0]
        return {"full": self.mean.expand(size, -1, -1)}
