"""Fixation maps from gaze (paper Sec. II-B, after DR(eye)VE): the window's gaze points of frame t are
projected with frame t's camera, one Gaussian per point, combined by max, normalised to sum 1.

Pixel convention: pixel (i, j) covers [j, j + 1) x [i, i + 1) in uv (u right, v down), centre (j + 0.5, i + 0.5),
the convention of `geometry.project`; maps are evaluated at pixel centres and `fixation_points` marks
the pixel that contains a point (floor of uv).

Speed: Gaussians of one sigma combined by max equal exp(-D^2 / 2) with D the (sigma-scaled) distance to the
nearest point, so each pixel needs only its nearest point. Maps are cut into tiles; for each tile only the
points that can be nearest to one of its pixels (and lie within CUTOFF sigmas) are evaluated, and a
pixel farther than CUTOFF sigmas from every point is 0 (the value there is below exp(-8) = 3.4e-4 of the
peak). All of it is vectorised over frames, tiles and points.
"""

from __future__ import annotations

import numpy as np

from gazeattn.geometry import project

__all__ = ["fixation_map", "fixation_points", "episode_gaze_uv", "episode_fixation_maps", "mean_fixation_map"]

CUTOFF = 4.0  # in sigmas: a Gaussian is taken as 0 beyond this distance from its centre
TILE = 16  # tile side in pixels
FRAMES_PER_PASS = 64  # frames drawn together (bounds the temporaries)


def _check_size(height, width) -> None:
    for name, v in (("height", height), ("width", width)):
        if not (isinstance(v, (int, np.integer)) and v > 0):
            raise ValueError(f"{name}: expected a positive int, got {v!r}")


def _check_sigma(sigma) -> None:
    if not (np.isscalar(sigma) and np.isfinite(sigma) and float(sigma) > 0):
        raise ValueError(f"sigma: expected a positive finite number of pixels, got {sigma!r}")


def _check_points(uv, valid) -> tuple[np.ndarray, np.ndarray]:
    uv = np.asarray(uv, dtype=np.float64)
    valid = np.asarray(valid)
    if uv.ndim < 2 or uv.shape[-1] != 2:
        raise ValueError(f"uv: expected shape (..., N, 2) of pixel coordinates, got {uv.shape}")
    if valid.shape != uv.shape[:-1]:
        raise ValueError(f"valid: expected shape {uv.shape[:-1]} to match uv, got {valid.shape}")
    if valid.dtype != np.bool_:
        raise ValueError(f"valid: expected a bool array, got {valid.dtype}")
    return uv, valid & np.isfinite(uv).all(axis=-1)


def _draw(uv: np.ndarray, valid: np.ndarray, height: int, width: int, sigma_x: float, sigma_y: float) -> np.ndarray:
    """Unnormalised max-of-Gaussians maps (T, H, W) float32 (peak 1) of points uv (T, K, 2), valid (T, K)."""
    t_count, k_count = valid.shape
    ny, nx = -(-height // TILE), -(-width // TILE)
    # pixel centres in sigma units, per tile: (tiles, TILE)
    cy = ((np.arange(ny * TILE) + 0.5) / sigma_y).reshape(ny, TILE)
    cx = ((np.arange(nx * TILE) + 0.5) / sigma_x).reshape(nx, TILE)
    px, py = uv[..., 0] / sigma_x, uv[..., 1] / sigma_y  # (T, K)
    # per axis: distance from each point to the nearest and farthest pixel centre of each tile row/column
    def span(c, p):
        lo, hi = c[:, 0][None, :, None], c[:, -1][None, :, None]
        p = p[:, None, :]
        near = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        far = np.maximum(np.abs(p - lo), np.abs(p - hi))
        return near**2, far**2  # (T, tiles, K)

    ny2, fy2 = span(cy, py)
    nx2, fx2 = span(cx, px)
    near = ny2[:, :, None, :] + nx2[:, None, :, :]  # (T, ny, nx, K)
    near[~np.broadcast_to(valid[:, None, None, :], near.shape)] = np.inf
    far = fy2[:, :, None, :] + fx2[:, None, :, :]
    far[~np.broadcast_to(valid[:, None, None, :], far.shape)] = np.inf
    # a point can be some pixel's nearest only if it is nearer than the best point's farthest pixel
    cand = (near <= far.min(axis=3, keepdims=True)) & (near <= CUTOFF**2)
    t, iy, ix, k = np.nonzero(cand)  # C order: grouped by tile (t, iy, ix)
    maps = np.zeros((t_count, ny, TILE, nx, TILE), dtype=np.float32)
    if len(t):
        dy2 = ((cy[iy] - py[t, k][:, None]) ** 2).astype(np.float32)
        dx2 = ((cx[ix] - px[t, k][:, None]) ** 2).astype(np.float32)
        d2 = dy2[:, :, None] + dx2[:, None, :]  # (pairs, TILE, TILE)
        tile_id = (t * ny + iy) * nx + ix
        starts = np.flatnonzero(np.r_[True, tile_id[1:] != tile_id[:-1]])
        d2 = np.minimum.reduceat(d2, starts, axis=0)
        vals = np.exp(d2 * np.float32(-0.5))
        vals[d2 > CUTOFF**2] = 0.0
        maps[t[starts], iy[starts], :, ix[starts], :] = vals
    return maps.reshape(t_count, ny * TILE, nx * TILE)[:, :height, :width]


def _normalised_maps(uv, valid, height, width, sigma_x, sigma_y) -> tuple[np.ndarray, np.ndarray]:
    """Sum-normalised maps (T, H, W) float32 and empty (T,) of points (T, K, 2), drawn in passes of frames."""
    maps = np.zeros((len(uv), height, width), dtype=np.float32)
    for a in range(0, len(uv), FRAMES_PER_PASS):
        b = a + FRAMES_PER_PASS
        maps[a:b] = _draw(uv[a:b], valid[a:b], height, width, sigma_x, sigma_y)
    sums = maps.reshape(len(maps), -1).sum(axis=1, dtype=np.float64)
    empty = ~(sums > 0)
    maps /= np.where(empty, 1.0, sums).astype(np.float32)[:, None, None]
    return maps, empty


def fixation_map(uv, valid, height: int, width: int, sigma: float) -> np.ndarray:
    """(H, W) float32 map, sum 1, of one Gaussian (std sigma px) per valid point uv (N, 2), combined by max; zeros if none."""
    _check_size(height, width)
    _check_sigma(sigma)
    uv, valid = _check_points(uv, valid)
    if uv.ndim != 2:
        raise ValueError(f"uv: expected shape (N, 2), got {uv.shape}")
    return _normalised_maps(uv[None], valid[None], height, width, float(sigma), float(sigma))[0][0]


def fixation_points(uv, valid, height: int, width: int) -> np.ndarray:
    """Binary map (H, W) bool of the pixels holding a valid point uv (N, 2); (T, N, 2) gives (T, H, W)."""
    _check_size(height, width)
    uv, valid = _check_points(uv, valid)
    lead = uv.shape[:-2]
    uv, valid = uv.reshape(-1, *uv.shape[-2:]), valid.reshape(-1, valid.shape[-1])
    with np.errstate(invalid="ignore"):
        col, row = np.floor(uv[..., 0]), np.floor(uv[..., 1])
    inside = valid & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    frame = np.broadcast_to(np.arange(len(uv))[:, None], inside.shape)
    out = np.zeros((len(uv), height, width), dtype=bool)
    out[frame[inside], row[inside].astype(np.intp), col[inside].astype(np.intp)] = True
    return out.reshape(*lead, height, width)


def episode_gaze_uv(
    gaze_world, cam_to_world, K, width: int, height: int, window: int = 12
) -> tuple[np.ndarray, np.ndarray]:
    """Gaze of frames t-window..t+window (T, 3) projected with frame t's camera -> uv (T, 2w+1, 2), valid (T, 2w+1).

    Slot j of frame t holds frame t + j - window; slots past the episode's ends and NaN gaze are invalid.
    """
    _check_size(height, width)
    gaze = np.asarray(gaze_world, dtype=np.float64)
    pose = np.asarray(cam_to_world, dtype=np.float64)
    if gaze.ndim != 2 or gaze.shape[1] != 3:
        raise ValueError(f"gaze_world: expected shape (T, 3), got {gaze.shape}")
    if pose.shape != (len(gaze), 4, 4):
        raise ValueError(f"cam_to_world: expected shape ({len(gaze)}, 4, 4) to match gaze_world, got {pose.shape}")
    if not (isinstance(window, (int, np.integer)) and window >= 0):
        raise ValueError(f"window: expected a non-negative int, got {window!r}")
    n, slots = len(gaze), 2 * window + 1
    source = np.arange(n)[:, None] + np.arange(-window, window + 1)[None, :]  # (T, S)
    inside = (source >= 0) & (source < n)
    points = gaze[np.clip(source, 0, max(n - 1, 0))].reshape(-1, 3)
    poses = np.repeat(pose, slots, axis=0)
    uv, valid = project(points, poses, K, width, height)
    return uv.reshape(n, slots, 2), valid.reshape(n, slots) & inside


def episode_fixation_maps(
    gaze_world,
    cam_to_world,
    K,
    width: int,
    height: int,
    sigma: float,
    window: int = 12,
    out_size: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Fixation maps F_t (T, H', W') float32, sum 1, and empty (T,) bool of an episode's gaze (T, 3) and poses (T, 4, 4).

    sigma is in pixels of the (width, height) camera image; out_size (H', W') draws the maps at that size,
    with uv and sigma scaled to it per axis. An empty frame (no valid point) has an all-zero map.
    """
    _check_sigma(sigma)
    uv, valid = episode_gaze_uv(gaze_world, cam_to_world, K, width, height, window)
    out_h, out_w = (height, width) if out_size is None else tuple(out_size)
    _check_size(out_h, out_w)
    sx, sy = out_w / width, out_h / height
    uv = uv * np.array([sx, sy])
    return _normalised_maps(uv, valid, out_h, out_w, float(sigma) * sx, float(sigma) * sy)


def mean_fixation_map(maps, empty) -> np.ndarray:
    """The data set's mean map G (H, W) float32, sum 1: the mean of maps (T, H, W) over frames not flagged empty (T,)."""
    maps = np.asarray(maps)
    empty = np.asarray(empty)
    if maps.ndim != 3:
        raise ValueError(f"maps: expected shape (T, H, W), got {maps.shape}")
    if empty.shape != maps.shape[:1] or empty.dtype != np.bool_:
        raise ValueError(f"empty: expected a bool array of shape {maps.shape[:1]}, got {empty.dtype} {empty.shape}")
    keep = ~empty
    if not keep.any():
        raise ValueError("empty: every frame is flagged empty, so there is no mean map")
    total = maps[keep].sum(axis=0, dtype=np.float64)
    s = total.sum()
    if not s > 0:
        raise ValueError("maps: the non-empty frames hold no mass (all zeros)")
    return (total / s).astype(np.float32)
