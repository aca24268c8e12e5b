"""Attention maps drawn over frames: the 'jet' heat map and its blend, for tensorboard grids, report figures and
episode videos alike (one blend, so every picture of a map looks the same)."""

from __future__ import annotations

import numpy as np
import torch


def heatmap(maps: torch.Tensor) -> torch.Tensor:
    """(B, H, W) maps -> (B, 3, H, W) 'jet' colours in [0, 1], each map scaled by its own maximum."""
    from matplotlib import colormaps

    scaled = maps / maps.flatten(1).amax(dim=1).clamp_min(1e-12)[:, None, None]
    lut = torch.as_tensor(colormaps["jet"](torch.linspace(0, 1, 256).numpy())[:, :3], dtype=torch.float32)
    return lut[(scaled.clamp(0, 1) * 255).round().long()].permute(0, 3, 1, 2)


def blend(frames: torch.Tensor, maps: torch.Tensor, alpha: float = 0.5) -> torch.Tensor:
    """(B, 3, H, W) frames in [0, 1] blended with the heat maps of (B, H, W) maps -> (B, 3, H, W)."""
    return (1 - alpha) * frames.clamp(0, 1) + alpha * heatmap(maps)


def overlay(image: np.ndarray, attention: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """An attention map (h, w) in 'jet' over an RGB image (H, W, 3) uint8 -> (H, W, 3) uint8 (the tensorboard blend)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image: expected (H, W, 3), got {image.shape}")
    frame = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)[None].float() / 255
    att = torch.as_tensor(np.asarray(attention, dtype=np.float32))[None, None]
    att = torch.nn.functional.interpolate(att, size=image.shape[:2], mode="bilinear", align_corners=False)
    out = blend(frame, att[:, 0].clamp_min(0), alpha)
    return (out[0].permute(1, 2, 0) * 255).round().byte().numpy()
