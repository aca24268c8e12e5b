"""The formulas of the gaze-guided imitation methods (docs/gaze-methods.md), as plain functions of tensors.

Maps are (B, 1, H, W) attention maps in [0, 1] (the `gaze` batch's `attention`) or feature maps (B, K, h, w).
A sample "has gaze" when its map has any mass; a zero map gives finite values here, and the agents leave such
samples out of their gaze losses (`masked_mean`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

CGL_EPS = 2.2204e-16  # the MIT benchmark's float64 eps, CGL's clipping of both maps


def has_gaze(attention: Tensor) -> Tensor:
    """(B,) bool: the samples whose map (B, 1, H, W) has any mass."""
    return attention.flatten(1).amax(1) > 0


def masked_mean(values: Tensor, keep: Tensor) -> Tensor:
    """The mean of values (B,) over the samples kept (B,) bool; 0 (still a graph node) when none is kept."""
    kept = torch.where(keep, values, torch.zeros_like(values))
    return kept.sum() / keep.sum().clamp_min(1)


FLAT = 1e-5  # a map whose range is below this fraction of its peak is flat: resizing rounds a constant map unevenly


def min_max(maps: Tensor, flat: float) -> Tensor:
    """Each map of (B, C, h, w) rescaled to [0, 1] over its own cells: (x - min) / (max - min); a flat map (range
    at most FLAT of its peak, so that rounding noise is not stretched to [0, 1]) gives `flat` everywhere."""
    cells = maps.flatten(1)
    low, high = cells.amin(1, keepdim=True), cells.amax(1, keepdim=True)
    span = high - low
    varied = span > FLAT * high.abs()
    scaled = (cells - low) / torch.where(varied, span, torch.ones_like(span))
    return torch.where(varied, scaled, torch.full_like(scaled, flat)).view_as(maps)


def peak_normalised(maps: Tensor) -> Tensor:
    """Each map of (B, C, H, W) divided by its maximum (max 1); a zero map stays zero."""
    peak = maps.flatten(1).amax(1).view(-1, *([1] * (maps.ndim - 1)))
    return maps / torch.where(peak > 0, peak, torch.ones_like(peak))


# GMD: gaze-modulated dropout (Chen et al. 2019, as GABRIL re-implements it)

def gmd_keep_probability(attention: Tensor, size: tuple[int, int], p: float = 0.7) -> Tensor:
    """Keep probability P = p * g + (1 - p) (B, 1, h, w) of a feature map of `size`: g the map (B, 1, H, W) resized
    bilinearly with antialiasing (each cell the average of the pixels it covers) and min-max scaled per sample;
    a flat map (no location to prefer) keeps everything."""
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p: the largest drop probability, in [0, 1], got {p}")
    g = F.interpolate(attention.float(), size=size, mode="bilinear", align_corners=False, antialias=True)
    return p * min_max(g, flat=1.0) + (1.0 - p)


def gaze_dropout(features: Tensor, keep: Tensor, training: bool) -> Tensor:
    """Features (B, K, h, w) times a mask (B, 1, h, w) shared by the channels: in training Bernoulli(keep) draws
    (no 1 / keep rescaling), in evaluation `keep` itself (the expected mask)."""
    mask = torch.bernoulli(keep) if training else keep
    return features * mask.to(features.dtype)


# CGL: coverage-based gaze loss (Saran et al. 2021)

def spatial_softmax(logits: Tensor) -> Tensor:
    """A (B, 1, h, w) map of one score per cell as a distribution over its cells (each map sums to 1), float32."""
    return torch.softmax(logits.float().flatten(1), dim=1).view_as(logits)


def coverage_target(attention: Tensor, size: tuple[int, int]) -> Tensor:
    """G (B, 1, h, w): the map area-resized (each cell the mean of its pixels) to `size`, summing to 1 (zero stays
    zero)."""
    g = F.interpolate(attention.float(), size=size, mode="area")
    total = g.flatten(1).sum(1).view(-1, 1, 1, 1)
    return g / torch.where(total > 0, total, torch.ones_like(total))


def coverage_loss(agent: Tensor, target: Tensor, eps: float = CGL_EPS) -> Tensor:
    """KL(G || A) (B,) = sum G log(G / A) over the cells of (B, 1, h, w) distributions, both clipped to [eps, 1]
    inside the log (CGL's form: a cell without target mass adds nothing)."""
    g, a = target.float(), agent.float()
    return (g * (g.clamp(eps, 1.0) / a.clamp(eps, 1.0)).log()).flatten(1).sum(1)


# GABRIL: regularising the encoder's activation map towards gaze (Banayeeanzade et al. 2025)

def activation_saliency(features: Tensor, size: tuple[int, int], beta: float = 50.0) -> Tensor:
    """The net's own saliency (B, 1, H, W) in [0, 1]: a = sum_k |z_k| of features (B, K, h, w), s = softmax(a / beta)
    over the h * w cells, bicubic upsampling to `size`, then min-max per sample (flat: 0)."""
    if beta <= 0:
        raise ValueError(f"beta: the softmax temperature must be > 0, got {beta}")
    a = features.float().abs().sum(1, keepdim=True)
    s = spatial_softmax(a / beta)
    return min_max(F.interpolate(s, size=size, mode="bicubic", align_corners=False), flat=0.0)


def gabril_regression(saliency: Tensor, attention: Tensor) -> Tensor:
    """(B,): the mean over pixels of (g_max - s)^2, g_max the map (B, 1, H, W) peak-normalised, s the net's."""
    return (peak_normalised(attention.float()) - saliency.float()).square().flatten(1).mean(1)


# GRIL: predicting the gaze location beside the action (Thakur et al. 2021, as GABRIL re-implements it)

def gaze_location(attention: Tensor) -> Tensor:
    """(B, 2) the map's ((B, 1, H, W) or (B, H, W)) centre of mass (x, y) in [0, 1] x [0, 1], pixel j's centre at (j + 0.5) / W (a zero map:
    the frame's centre)."""
    maps = (attention[:, 0] if attention.ndim == 4 else attention).float()  # (B, H, W)
    h, w = maps.shape[-2:]
    total = maps.sum((1, 2))
    safe = torch.where(total > 0, total, torch.ones_like(total))
    xs = (torch.arange(w, device=maps.device, dtype=maps.dtype) + 0.5) / w
    ys = (torch.arange(h, device=maps.device, dtype=maps.dtype) + 0.5) / h
    x = (maps.sum(1) * xs).sum(1) / safe
    y = (maps.sum(2) * ys).sum(1) / safe
    centre = torch.full_like(x, 0.5)
    return torch.stack([torch.where(total > 0, x, centre), torch.where(total > 0, y, centre)], dim=1)


def location_error(predicted: Tensor, target: Tensor) -> Tensor:
    """(B,): the mean squared error of predicted (B, 2) against target (B, 2) gaze locations."""
    return (predicted.float() - target.float()).square().mean(1)
