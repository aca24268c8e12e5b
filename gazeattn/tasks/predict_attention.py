"""AttentionPredictor: a trained gaze model run over driving clips, giving max-scaled (B, 88, 200) maps."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from lightning.pytorch import LightningModule
from torch import Tensor, nn

from gazeattn.checkpoints import load_model_weights
from gazeattn.data.sidecars import MAP_SHAPE
from gazeattn.models.batch_invariant import batch_invariant


def max_scaled(maps: Tensor) -> Tensor:
    """(B, H, W) maps >= 0 divided by their own maximum (a zero map stays zero)."""
    top = maps.flatten(1).amax(dim=1).clamp_min(torch.finfo(maps.dtype).tiny)
    return maps / top[:, None, None]


class AttentionPredictor(LightningModule):
    """Predict-only wrapper: `model` (e.g. IntentionBranched) with the weights of a SaliencyTask `checkpoint`.

    predict_step returns {"attention": (B, 88, 200) float in [0, 1] (max-scaled), "sidecar", "row"}. Each map is
    the same whatever batch it is computed in (`gazeattn.models.batch_invariant`): offline, and online in the loop.
    """

    model_kind = "gaze"  # gazeattn.precision: fp32, as the gaze model was trained

    def __init__(self, model: nn.Module, checkpoint: str) -> None:
        """checkpoint: a SaliencyTask checkpoint of `model`'s class, or its run folder (loaded with weights_only=True)."""
        super().__init__()
        self.save_hyperparameters(ignore=["model"])
        self.model = batch_invariant(model)

    def setup(self, stage: str) -> None:
        """Load the checkpoint (here, not in __init__, so a bad one is a one-line error of the CLI)."""
        load_model_weights(self.model, self.hparams.checkpoint)
        self.model.eval()

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Gaze batch -> attention maps (B, 88, 200), bilinearly resized from the model's full size, max-scaled."""
        full = self.model(batch)["full"].float().clamp_min(0).unsqueeze(1)
        maps = F.interpolate(full, size=MAP_SHAPE, mode="bilinear", align_corners=False, antialias=True)
        return max_scaled(maps.squeeze(1).clamp_min(0))

    def predict_step(self, batch: dict[str, Tensor], batch_idx: int) -> dict[str, Tensor]:
        return {"attention": self(batch), "sidecar": batch["sidecar"], "row": batch["row"]}
