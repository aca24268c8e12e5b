"""Conditional Imitation Learning agents (Codevilla et al. 2018) and the paper's dual-branch agent (Figure 6).

CIL: an image module of 8 convs (32, 32, 64, 64, 128, 128, 256, 256; kernels 5 then 3; strides
2, 1, 2, 1, 2, 1, 1, 1; no padding; batch norm, ReLU) and FC 512, 512; a speed module FC 128, 128; a joint
FC 512; five branch heads (follow, left, right, straight, none) of FC 256, 256 and a linear layer giving
steer, throttle, brake and speed. The command chooses the head. Dropout as the released agent: none on the
convs, 30% on the image FCs, 50% on the speed FCs, the joint FC and each head's first FC. Xavier-uniform
weights and bias 0.1, as COiLTraine initialises. The reference nets have 4 heads of 3 controls and a
separate speed head; the paper uses 5 heads of 4 outputs, as here. `width` scales every layer (1 = paper).

DualBranchCIL: two such conv stacks sharing no weights, one on the raw image and one on the hard-masked
image (AGIL-style); their features are concatenated and go through two FC layers (512, 512), then the
same speed module, joint layer and command branching.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from gazeattn.models.width import scaled
from gazeattn.vocab import COMMANDS

CONV_CHANNELS = (32, 32, 64, 64, 128, 128, 256, 256)
CONV_KERNELS = (5, 3, 3, 3, 3, 3, 3, 3)
CONV_STRIDES = (2, 1, 2, 1, 2, 1, 1, 1)
IMAGE_SIZE = (88, 200)
OUTPUTS = 4  # steer, throttle, brake, speed


def _fc(n_in: int, n_out: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, n_out), nn.Dropout(dropout), nn.ReLU(inplace=True))


class ConvStack(nn.Sequential):
    """The CIL image convs: (B, in_channels, 88, 200) -> flattened features (B, 8192 * width). Conv block j
    (1-based: conv, batch norm, ReLU) is modules 3 (j - 1) to 3 j - 1; `block_end(j)` is its ReLU's index."""

    def __init__(self, width: float = 1.0, in_channels: int = 3) -> None:
        layers: list[nn.Module] = []
        c_in = in_channels
        for c, k, s in zip(CONV_CHANNELS, CONV_KERNELS, CONV_STRIDES, strict=True):
            c_out = scaled(c, width)
            layers += [nn.Conv2d(c_in, c_out, k, stride=s), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)]
            c_in = c_out
        super().__init__(*layers, nn.Flatten())
        with torch.no_grad():
            self.out_features = int(self.eval()(torch.zeros(1, in_channels, *IMAGE_SIZE)).shape[1])
        self.train()

    @staticmethod
    def block_end(block: int) -> int:
        """The index of conv block `block`'s ReLU (1-based block, 1..8): its output map is that module's."""
        if not 1 <= block <= len(CONV_CHANNELS):
            raise ValueError(f"block: a conv block of the CIL stack, 1..{len(CONV_CHANNELS)}, got {block}")
        return 3 * block - 1


class BranchedControl(nn.Module):
    """Speed module, joint layer and the five command heads: image features (B, F) -> controls (B, 4)."""

    def __init__(self, image_features: int, width: float = 1.0, dropout: float = 1.0) -> None:
        super().__init__()
        speed, joint, head = scaled(128, width), scaled(512, width), scaled(256, width)
        p = 0.5 * dropout
        self.speed = nn.Sequential(_fc(1, speed, p), _fc(speed, speed, p))
        self.joint = _fc(image_features + speed, joint, p)
        self.heads = nn.ModuleList(
            nn.Sequential(_fc(joint, head, p), _fc(head, head, 0.0), nn.Linear(head, OUTPUTS)) for _ in COMMANDS
        )

    def forward(self, features: Tensor, speed: Tensor, command: Tensor) -> Tensor:
        """features (B, F), speed (B, 1), command (B,) long 0..4 -> the command's head output (B, 4)."""
        joint = self.joint(torch.cat([features, self.speed(speed)], dim=1))
        outputs = torch.stack([head(joint) for head in self.heads], dim=1)  # (B, 5, 4); the heads are small
        return outputs[torch.arange(len(command), device=command.device), command]


def _check(width: float, dropout: float) -> None:
    if width <= 0:
        raise ValueError(f"width: must be > 0, got {width}")
    if not 0.0 <= dropout <= 1.0:
        raise ValueError(f"dropout: a multiplier of the reference rates in [0, 1], got {dropout}")


def init_cil(module: nn.Module) -> None:
    """Xavier-uniform weights and bias 0.1 on every conv and linear layer (COiLTraine's init)."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.xavier_uniform_(m.weight)
            nn.init.constant_(m.bias, 0.1)


class CIL(nn.Module):
    """CIL agent: batch {image (B, 3, 88, 200) in [0, 1], speed (B, 1), command (B,)} -> (B, 4).

    `width` scales every layer; `dropout` scales the reference's dropout rates (1: 30% / 50%; 0: none).
    """

    def __init__(self, width: float = 1.0, dropout: float = 1.0) -> None:
        super().__init__()
        _check(width, dropout)
        self.convs = ConvStack(width)
        fc = scaled(512, width)
        p = 0.3 * dropout
        self.image_fc = nn.Sequential(_fc(self.convs.out_features, fc, p), _fc(fc, fc, p))
        self.control = BranchedControl(fc, width, dropout)
        init_cil(self)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (B, 4) from the head of each sample's command."""
        features = self.image_fc(self.convs(batch["image"]))
        return self.control(features, batch["speed"], batch["command"])


class DualBranchCIL(nn.Module):
    """Dual-branch agent: {image, image_masked (B, 3, 88, 200), speed (B, 1), command (B,)} -> (B, 4)."""

    def __init__(self, width: float = 1.0, dropout: float = 1.0) -> None:
        super().__init__()
        _check(width, dropout)
        self.convs_raw = ConvStack(width)
        self.convs_masked = ConvStack(width)
        fc = scaled(512, width)
        n_in = self.convs_raw.out_features + self.convs_masked.out_features
        p = 0.3 * dropout
        self.image_fc = nn.Sequential(_fc(n_in, fc, p), _fc(fc, fc, p))
        self.control = BranchedControl(fc, width, dropout)
        init_cil(self)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (B, 4) from raw and hard-masked images through the command's head."""
        features = torch.cat([self.convs_raw(batch["image"]), self.convs_masked(batch["image_masked"])], dim=1)
        return self.control(self.image_fc(features), batch["speed"], batch["command"])
