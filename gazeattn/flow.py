"""Dense optical flow with OpenCV's Farneback algorithm (the paper's choice), and its int16 quantisation.

Standalone: the gaze cache (`gazeattn prepare`) and the driving agents' flow inputs both call `farneback`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import cv2
import numpy as np

from gazeattn.errors import GazeattnError

__all__ = [
    "FARNEBACK_DEFAULTS",
    "FLOW_QUANT",
    "farneback",
    "farneback_params",
    "episode_flow",
    "quantise_flow",
    "dequantise_flow",
    "resize_flow",
]

# the usual OpenCV tutorial values (cv2.calcOpticalFlowFarneback's documented example)
FARNEBACK_DEFAULTS: dict[str, float | int] = {
    "pyr_scale": 0.5,
    "levels": 3,
    "winsize": 15,
    "iterations": 3,
    "poly_n": 5,
    "poly_sigma": 1.2,
    "flags": 0,
}

FLOW_QUANT = 64.0  # stored int16 = round(flow_px * FLOW_QUANT): steps of 1/64 px, range +-512 px


def farneback_params(params: dict) -> dict:
    """All Farneback parameters: the defaults updated by `params` (checked; ValueError names a bad one)."""
    unknown = sorted(set(params) - set(FARNEBACK_DEFAULTS))
    if unknown:
        raise GazeattnError(f"farneback: unknown parameter(s) {unknown}; known: {sorted(FARNEBACK_DEFAULTS)}")
    out = {**FARNEBACK_DEFAULTS, **params}
    for key in ("levels", "winsize", "iterations", "poly_n", "flags"):
        out[key] = int(out[key])
    if not 0.0 < float(out["pyr_scale"]) < 1.0:
        raise GazeattnError(f"farneback: pyr_scale must be in (0, 1), got {out['pyr_scale']!r}")
    if out["winsize"] < 1 or out["levels"] < 0 or out["iterations"] < 1 or out["poly_n"] not in (5, 7):
        raise GazeattnError(
            f"farneback: bad parameters {out} (winsize >= 1, levels >= 0, iterations >= 1, poly_n 5 or 7)"
        )
    return out


def _grey(rgb: np.ndarray, name: str) -> np.ndarray:
    img = np.asarray(rgb)
    if np.issubdtype(img.dtype, np.floating):  # floats are taken as [0, 1]
        img = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise GazeattnError(f"{name}: expected uint8 or float in [0, 1], got dtype {img.dtype}")
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    raise GazeattnError(f"{name}: expected an (H, W, 3) RGB or (H, W) grey image, got shape {img.shape}")


def farneback(prev_rgb: np.ndarray, next_rgb: np.ndarray, **params) -> np.ndarray:
    """Flow (H, W, 2) float32 in pixels (dx, dy) from prev to next; inputs (H, W, 3) RGB (uint8, or float in [0, 1]), compared in grey."""
    p = farneback_params(params)
    a, b = _grey(prev_rgb, "prev_rgb"), _grey(next_rgb, "next_rgb")
    if a.shape != b.shape:
        raise GazeattnError(f"farneback: frame shapes differ: {a.shape} vs {b.shape}")
    flow = cv2.calcOpticalFlowFarneback(
        a,
        b,
        None,
        p["pyr_scale"],
        p["levels"],
        p["winsize"],
        p["iterations"],
        p["poly_n"],
        p["poly_sigma"],
        p["flags"],
    )
    return flow.astype(np.float32, copy=False)


def episode_flow(frames: Iterable[np.ndarray], **params) -> Iterator[np.ndarray]:
    """Yield flow (H, W, 2) for each frame t: from frame t-1 to t; frame 0 gets zeros (no predecessor)."""
    prev = None
    for frame in frames:
        if prev is None:
            yield np.zeros(frame.shape[:2] + (2,), np.float32)
        else:
            yield farneback(prev, frame, **params)
        prev = frame


def resize_flow(flow: np.ndarray, height: int, width: int) -> np.ndarray:
    """Flow (H, W, 2) resized to (height, width, 2), vectors rescaled to the new pixel units."""
    h, w = flow.shape[:2]
    out = cv2.resize(flow, (width, height), interpolation=cv2.INTER_AREA if height <= h else cv2.INTER_LINEAR)
    out[..., 0] *= width / w
    out[..., 1] *= height / h
    return out.astype(np.float32, copy=False)


def quantise_flow(flow: np.ndarray, quant: float = FLOW_QUANT) -> np.ndarray:
    """Flow (..., 2) float pixels -> int16 steps of 1/quant px (saturating)."""
    info = np.iinfo(np.int16)
    return np.clip(np.rint(np.asarray(flow) * quant), info.min, info.max).astype(np.int16)


def dequantise_flow(q: np.ndarray, quant: float = FLOW_QUANT) -> np.ndarray:
    """int16 flow (..., 2) -> float32 pixels."""
    return np.asarray(q, dtype=np.float32) / np.float32(quant)
