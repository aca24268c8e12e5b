"""GazeModel: what every gaze model offers SaliencyTask (the DR(eye)VE variants and the Table I baselines)."""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import nn

from gazeattn.metrics.functional import EPS, kld


def dreyeve_loss(out: Mapping[str, torch.Tensor], batch: Mapping[str, torch.Tensor], eps: float = EPS) -> torch.Tensor:
    """DR(eye)VE loss: mean KL(target || full) plus mean KL(target_crop || crop) when the model gives a crop map."""
    loss = kld(out["full"], batch["target"], eps).mean()
    if "crop" in out:
        loss = loss + kld(out["crop"], batch["target_crop"], eps).mean()
    return loss


class GazeModel(nn.Module):
    """A gaze model: `forward(batch) -> {"full": (B, Hf, Wf) >= 0, "crop": (B, h, w) optional}`, its training
    `loss(out, batch, eps)` (by default DR(eye)VE's KL on both streams) and `set_mean_map(G)`, called with the
    training mean fixation map (Hf, Wf) before training or testing (by default unused)."""

    def loss(self, out: Mapping[str, torch.Tensor], batch: Mapping[str, torch.Tensor], eps: float = EPS) -> torch.Tensor:
        """The training loss of a batch's output (scalar); eps: the KL regulariser."""
        return dreyeve_loss(out, batch, eps)

    def set_mean_map(self, mean: torch.Tensor) -> None:
        """Take the training mean map G (Hf, Wf) (a prior, a baseline or the prediction itself); unused here."""
