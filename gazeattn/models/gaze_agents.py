"""Published ways of using gaze in an imitation agent, on the CIL net (docs/gaze-methods.md).

Each agent keeps CIL's conv stack, image FCs, speed module, joint layer and command heads (gazeattn.models.cil)
and adds one method's use of the attention map, the `gaze` batch's `attention` (B, 1, 88, 200) in [0, 1]:

- GMDCIL: gaze-modulated dropout of a conv block's map (keep probability 0.7 g + 0.3). Gaze at test.
- AGILCIL: a second conv stack on the hard-masked frame (the `dual` batch); the two stacks' features averaged.
  Gaze at test.
- ViSaRLCIL: the map as a fourth input channel. Gaze at test.
- CGLCIL: coverage loss KL(G || A) of a 1x1-conv spatial softmax A on a conv block's map. Train-only gaze.
- GABRILCIL: MSE between the block's own saliency (softmax of its summed |activations|) and the map. Train-only.
- GRILCIL: an MLP head predicting the map's centre of mass from the image features. Train-only gaze.

The train-only agents (`gaze_at_test = False`) read `attention` only in `forward_with_loss(batch) -> (controls,
gaze loss)`, which AgentTask calls in training, weighting the two losses by the agent's `loss_weights`; their
`forward` needs the raw batch alone, so they drive without a gaze model. The formulas are gazeattn.models.gaze_losses.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor, nn

from gazeattn.models import gaze_losses as L
from gazeattn.models.cil import BranchedControl, ConvStack, _check, _fc, init_cil
from gazeattn.models.width import scaled

__all__ = ["GMDCIL", "AGILCIL", "ViSaRLCIL", "CGLCIL", "GABRILCIL", "GRILCIL", "run_stack"]


def run_stack(convs: ConvStack, image: Tensor, blocks: Sequence[int] = (),
              at: Callable[[int, Tensor], Tensor] | None = None) -> tuple[Tensor, dict[int, Tensor]]:
    """The stack's flattened features of `image`, and the map (B, K, h, w) after the ReLU of each of `blocks`
    (1-based); `at(block, map)` replaces that map before the next block reads it."""
    ends = {convs.block_end(b): b for b in blocks}
    maps: dict[int, Tensor] = {}
    x = image
    for i, module in enumerate(convs):
        x = module(x)
        if i in ends:
            if at is not None:
                x = at(ends[i], x)
            maps[ends[i]] = x
    return x, maps


def _channels(convs: ConvStack, block: int) -> int:
    return convs[convs.block_end(block) - 2].out_channels  # the block's conv


class _GazeCIL(nn.Module):
    """CIL's layers under CIL's names (convs, image_fc, control); subclasses add theirs, then `init_cil`."""

    gaze_at_test = True  # whether the net reads the attention map at test (a gaze model in the loop)

    def __init__(self, width: float, dropout: float, in_channels: int = 3) -> None:
        super().__init__()
        _check(width, dropout)
        self.convs = ConvStack(width, in_channels)
        self.fc_width = scaled(512, width)
        p = 0.3 * dropout
        self.image_fc = nn.Sequential(_fc(self.convs.out_features, self.fc_width, p), _fc(self.fc_width, self.fc_width, p))
        self.control = BranchedControl(self.fc_width, width, dropout)

    def controls(self, features: Tensor, batch: dict[str, Tensor]) -> Tensor:
        """The command's head output (B, 4) of the flattened conv features."""
        return self.control(self.image_fc(features), batch["speed"], batch["command"])


class GMDCIL(_GazeCIL):
    """Gaze-modulated dropout (Chen et al. 2019): {image, attention, speed, command} -> (B, 4).

    After the ReLU of each of `blocks` (default conv block 4, 17 x 45 at 88 x 200), the map is multiplied by one
    mask per location shared by its channels, keep probability P = p g + (1 - p) (gaze_losses.gmd_keep_probability):
    Bernoulli(P) draws in training, P itself in evaluation, so the map is needed at test. IGMD, the original
    placement, is blocks (1, 2).
    """

    def __init__(self, width: float = 1.0, dropout: float = 1.0, p: float = 0.7, blocks: Sequence[int] = (4,)) -> None:
        super().__init__(width, dropout)
        if not blocks:
            raise ValueError("blocks: at least one conv block to modulate")
        for b in blocks:
            self.convs.block_end(b)  # ValueError naming a block outside the stack
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p: the largest drop probability, in [0, 1], got {p}")
        self.p, self.blocks = float(p), tuple(int(b) for b in blocks)
        init_cil(self)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (B, 4) with the gaze-modulated mask on the chosen blocks."""
        attention = batch["attention"]

        def modulate(block: int, h: Tensor) -> Tensor:
            return L.gaze_dropout(h, L.gmd_keep_probability(attention, tuple(h.shape[-2:]), self.p), self.training)

        features, _ = run_stack(self.convs, batch["image"], self.blocks, modulate)
        return self.controls(features, batch)


class AGILCIL(_GazeCIL):
    """AGIL (Zhang et al. 2018): {image, image_masked (the `dual` batch), speed, command} -> (B, 4).

    Two conv stacks sharing no weights, one on the raw frame and one on the hard-masked frame I * F; their
    flattened features are averaged, (E1(I) + E2(I * F)) / 2, and go through CIL's image FCs. DualBranchCIL
    concatenates the two instead, so its first image FC reads twice the features (twice its weights) and each
    stack keeps weights of its own there; here the stacks must agree on one feature space and the FCs are CIL's.
    """

    def __init__(self, width: float = 1.0, dropout: float = 1.0) -> None:
        super().__init__(width, dropout)
        self.convs_masked = ConvStack(width)
        init_cil(self)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (B, 4) from the mean of the raw and masked stacks' features."""
        features = 0.5 * (self.convs(batch["image"]) + self.convs_masked(batch["image_masked"]))
        return self.controls(features, batch)


class ViSaRLCIL(_GazeCIL):
    """ViSaRL's CNN form (Liang et al. 2024): {image, attention, speed, command} -> (B, 4), the map as a fourth
    input channel of the conv stack, so the map is needed at test."""

    def __init__(self, width: float = 1.0, dropout: float = 1.0) -> None:
        super().__init__(width, dropout, in_channels=4)
        init_cil(self)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (B, 4) from the frame and its map stacked as (B, 4, 88, 200)."""
        image = batch["image"]
        return self.controls(self.convs(torch.cat([image, batch["attention"].to(image.dtype)], dim=1)), batch)


class _TrainOnlyGazeCIL(_GazeCIL):
    """A net whose gaze loss needs the map in training only: `forward` reads {image, speed, command}."""

    gaze_at_test = False
    loss_weights: tuple[float, float] = (1.0, 1.0)  # (behaviour cloning, gaze loss) in the training loss

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (B, 4) of the raw frame (no attention read)."""
        return self.controls(self.convs(batch["image"]), batch)

    def forward_with_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """(controls (B, 4), the gaze loss ()) of one forward, the loss over the samples whose map has mass."""
        raise NotImplementedError


def _gaze_weight(gaze_weight: float) -> float:
    if gaze_weight < 0:
        raise ValueError(f"gaze_weight: the gaze loss's weight must be >= 0, got {gaze_weight}")
    return float(gaze_weight)


class CGLCIL(_TrainOnlyGazeCIL):
    """Coverage-based gaze loss (Saran et al. 2021): CIL trained with (1 - alpha) L_BC + alpha KL(G || A).

    A = spatial softmax of a 1x1 conv (K -> 1) of conv block `block`'s map (default 4, 17 x 45), G = the map
    area-resized to that block and summing to 1 (gaze_losses.coverage_loss). Train-only gaze.
    """

    def __init__(self, width: float = 1.0, dropout: float = 1.0, block: int = 4, alpha: float = 0.01) -> None:
        super().__init__(width, dropout)
        if not 0.0 <= alpha < 1.0:
            raise ValueError(f"alpha: the gaze loss's share of the training loss, in [0, 1), got {alpha}")
        self.block, self.alpha = int(block), float(alpha)
        self.coverage = nn.Conv2d(_channels(self.convs, self.block), 1, kernel_size=1)
        self.loss_weights = (1.0 - self.alpha, self.alpha)
        init_cil(self)

    def forward_with_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        features, maps = run_stack(self.convs, batch["image"], (self.block,))
        agent = L.spatial_softmax(self.coverage(maps[self.block]))
        attention = batch["attention"]
        kl = L.coverage_loss(agent, L.coverage_target(attention, tuple(agent.shape[-2:])))
        return self.controls(features, batch), L.masked_mean(kl, L.has_gaze(attention))


class GABRILCIL(_TrainOnlyGazeCIL):
    """GABRIL (Banayeeanzade et al. 2025): CIL trained with L_BC + gaze_weight mean (g_max - s)^2.

    s = the net's saliency of conv block `block` (default 5, 8 x 22): softmax of sum_k |z_k| / beta over its
    cells, bicubic to 88 x 200, min-max per sample (gaze_losses.activation_saliency); g_max the map with max 1.
    Train-only gaze.
    """

    def __init__(self, width: float = 1.0, dropout: float = 1.0, block: int = 5, beta: float = 50.0,
                 gaze_weight: float = 10.0) -> None:
        super().__init__(width, dropout)
        if beta <= 0:
            raise ValueError(f"beta: the softmax temperature must be > 0, got {beta}")
        self.convs.block_end(block)
        self.block, self.beta = int(block), float(beta)
        self.loss_weights = (1.0, _gaze_weight(gaze_weight))
        init_cil(self)

    def forward_with_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        features, maps = run_stack(self.convs, batch["image"], (self.block,))
        attention = batch["attention"]
        saliency = L.activation_saliency(maps[self.block], tuple(attention.shape[-2:]), self.beta)
        error = L.gabril_regression(saliency, attention)
        return self.controls(features, batch), L.masked_mean(error, L.has_gaze(attention))


class GRILCIL(_TrainOnlyGazeCIL):
    """GRIL (Thakur et al. 2021, as GABRIL re-implements it): CIL trained with L_BC + gaze_weight MSE of a head
    (image features F -> F -> 2) predicting the map's centre of mass (x, y) in [0, 1]. Train-only gaze."""

    def __init__(self, width: float = 1.0, dropout: float = 1.0, gaze_weight: float = 10.0) -> None:
        super().__init__(width, dropout)
        self.gaze_head = nn.Sequential(nn.Linear(self.fc_width, self.fc_width), nn.ReLU(inplace=True),
                                       nn.Linear(self.fc_width, 2))
        self.loss_weights = (1.0, _gaze_weight(gaze_weight))
        init_cil(self)

    def forward_with_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        image_features = self.image_fc(self.convs(batch["image"]))
        controls = self.control(image_features, batch["speed"], batch["command"])
        attention = batch["attention"]
        error = L.location_error(self.gaze_head(image_features), L.gaze_location(attention))
        return controls, L.masked_mean(error, L.has_gaze(attention))

