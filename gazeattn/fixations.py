"""Fixation maps from gaze (paper Sec. II-B, after DR(eye)VE): the window's gaze points of frame t are
projected with frame t's camera, one Gaussian per point, combined by max, normalised to sum 1.

Pixel convention: pixel (i, j) covers [j, j + 1) x [i, i + 1) in uv (u right, v down), centre (j + 0.5, i + 0.5),
the convention of `geometry.project`; maps are evaluated at pixel centres and `fixation_points` marks
the pixel that contains a point (floor of uv).

Speed: Gaussians of one sigma combined by max equal exp(-D^2 / 2), D the (sigma-scaled) distance to the
nearest point, so each pixel needs only the points that can be its nearest. A frame's map is cut into
tiles; a tile whose four corners share their nearest point lies in that point's (convex) Voronoi cell
and needs only it; other tiles keep the points that pass a distance and a bisector test. Only those
(tile, point) pairs are evaluated, vectorised over tiles and points, and a pixel farther than CUTOFF
sigmas from every point is 0 (the value there is below exp(-8) = 3.4e-4 of the peak), so the cost
follows the covered area, not points x pixels.
"""

from __future__ import annotations

import functools

import numpy as np

from gazeattn.geometry import project

__all__ = ["fixation_map", "fixation_points", "episode_gaze_uv", "episode_fixation_maps", "mean_fixation_map"]

CUTOFF = 4.0  # in sigmas: a Gaussian is taken as 0 beyond this distance from its centre
TILE = (16, 32)  # tile rows, columns in pixels


def _check_size(height, width) -> None:
    for name, v in (("height", height), ("width", width)):
        if not (isinstance(v, (int, np.integer)) and v > 0):
            raise ValueError(f"{name}: expected a positive int, got {v!r}")


def _check_sigma(sigma) -> None:
    if not (np.isscalar(sigma) and np.isfinite(sigma) and float(sigma) > 0):
        raise ValueError(f"sigma: expected a positive finite number of pixels, got {sigma!r}")


def _check_out_size(out_size) -> tuple[int, int]:
    size = tuple(out_size) if isinstance(out_size, (tuple, list)) else ()
    if len(size) != 2 or not all(isinstance(v, (int, np.integer)) and v > 0 for v in size):
        raise ValueError(f"out_size: expected (height, width) of positive ints, got {out_size!r}")
    return int(size[0]), int(size[1])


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


def _tile_bounds(first: int, count: int, size: int, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest pixel centre (count, 1), in sigma units, of `count` tiles from tile `first` on one axis."""
    lo = ((first + np.arange(count)) * size + 0.5) / sigma
    return lo[:, None], lo[:, None] + (size - 1) / sigma


def _axis_distances(lo: np.ndarray, hi: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared distances (tiles, n) on one axis from points p (n,) to the nearest and the farthest centre of each tile."""
    near = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    far = np.maximum(np.abs(p - lo), np.abs(p - hi))
    return near**2, far**2


@functools.lru_cache(maxsize=16)
def _basis(ty: int, tx: int, sigma_y: float, sigma_x: float) -> np.ndarray:
    """(4, ty * tx) with [1, qy, qx, |q|^2] @ basis = squared distances of a tile's pixels to q (sigma units)."""
    ly = np.repeat((np.arange(ty) + 0.5) / sigma_y, tx)
    lx = np.tile((np.arange(tx) + 0.5) / sigma_x, ty)
    basis = np.stack([ly**2 + lx**2, -2 * ly, -2 * lx, np.ones_like(ly)])
    basis.flags.writeable = False
    return basis


def _draw(out: np.ndarray, u: np.ndarray, v: np.ndarray, sigma_x: float, sigma_y: float) -> bool:
    """Write the max of Gaussians at points (u, v) (n,) pixels, normalised to sum 1, into the zeroed map out (H, W).

    Returns False (and writes nothing) when no pixel is within the cutoff of a point.
    """
    height, width = out.shape
    (ty, tx), cut = TILE, CUTOFF
    px, py = u / sigma_x, v / sigma_y  # points in sigma units
    # the rectangle of tiles within reach of some point
    y0 = max(0, int(np.floor((py.min() - cut) * sigma_y / ty)))
    y1 = min(-(-height // ty), int(np.ceil((py.max() + cut) * sigma_y / ty)))
    x0 = max(0, int(np.floor((px.min() - cut) * sigma_x / tx)))
    x1 = min(-(-width // tx), int(np.ceil((px.max() + cut) * sigma_x / tx)))
    if y1 <= y0 or x1 <= x0:
        return False
    ny, nx = y1 - y0, x1 - x0
    lo_y, hi_y = _tile_bounds(y0, ny, ty, sigma_y)
    lo_x, hi_x = _tile_bounds(x0, nx, tx, sigma_x)
    near_y, far_y = _axis_distances(lo_y, hi_y, py)  # (ny, n)
    near_x, far_x = _axis_distances(lo_x, hi_x, px)
    # Voronoi cells are convex: a tile whose 4 corner pixels share their nearest point lies in that
    # point's cell, so that point is its one candidate (if within the cutoff)
    corner_y2 = (np.concatenate([lo_y, hi_y], axis=1)[:, :, None] - py) ** 2  # (ny, 2, n)
    corner_x2 = (np.concatenate([lo_x, hi_x], axis=1)[:, :, None] - px) ** 2
    nearest = (corner_y2[:, :, None, None, :] + corner_x2[None, None, :, :, :]).argmin(axis=4)
    nearest = nearest.transpose(0, 2, 1, 3).reshape(ny, nx, 4)
    agree = (nearest == nearest[:, :, :1]).all(axis=2)
    iy_a, ix_a = np.nonzero(agree)
    k_a = nearest[iy_a, ix_a, 0]
    inside = near_y[iy_a, k_a] + near_x[ix_a, k_a] <= cut**2
    # other tiles: point k can be a pixel's nearest only if it is nearer than the best point's farthest
    # pixel and within the cutoff, and, for every other point j, on its side of their bisector somewhere
    # in the tile: min over the tile of p.(P_j - P_k) <= (|P_j|^2 - |P_k|^2) / 2 (linear: at a corner)
    iy_o, ix_o = np.nonzero(~agree)
    near = near_y[iy_o] + near_x[ix_o]  # (other tiles, n)
    far = far_y[iy_o] + far_x[ix_o]
    t_o, k_o = np.nonzero((near <= far.min(axis=1, keepdims=True)) & (near <= cut**2))
    iy_o, ix_o = iy_o[t_o], ix_o[t_o]
    ay, ax = py[None, :] - py[:, None], px[None, :] - px[:, None]  # (k, j)
    sq = px**2 + py**2
    half_rhs = 0.5 * (sq[None, :] - sq[:, None]) + 1e-9 * (1.0 + sq[None, :] + sq[:, None])
    side_y = np.minimum(lo_y[:, :, None] * ay, hi_y[:, :, None] * ay)  # (ny, k, j)
    side_x = np.minimum(lo_x[:, :, None] * ax, hi_x[:, :, None] * ax)  # (nx, k, j)
    keep = (side_y[iy_o, k_o] + side_x[ix_o, k_o] <= half_rhs[k_o]).all(axis=1)
    iy = np.concatenate([iy_a[inside], iy_o[keep]])
    ix = np.concatenate([ix_a[inside], ix_o[keep]])
    k = np.concatenate([k_a[inside], k_o[keep]])
    if not len(k):
        return False
    order = np.argsort(iy * nx + ix, kind="stable")
    iy, ix, k = iy[order], ix[order], k[order]
    new = np.r_[True, (iy[1:] != iy[:-1]) | (ix[1:] != ix[:-1])]
    group, first = np.cumsum(new) - 1, np.flatnonzero(new)
    rank = np.arange(len(k)) - first[group]
    # tiles by candidate count, most first: the r-th candidates of all the tiles that have one are then
    # the first rows, and min-combining them is an operation on slices
    by_count = np.argsort(-np.diff(np.r_[first, len(k)]), kind="stable")
    place = np.empty_like(by_count)
    place[by_count] = np.arange(len(by_count))
    pairs = np.lexsort((place[group], rank))
    iy, ix, k = iy[pairs], ix[pairs], k[pairs]
    qy = py[k] - (y0 + iy) * (ty / sigma_y)
    qx = px[k] - (x0 + ix) * (tx / sigma_x)
    coef = np.stack([np.ones_like(qy), qy, qx, qy**2 + qx**2], axis=1)
    basis = _basis(ty, tx, sigma_y, sigma_x)
    bounds = np.r_[0, np.cumsum(np.bincount(rank))]
    tiles = len(first)
    d2 = coef[:tiles] @ basis  # (tiles, ty * tx): each tile's first candidate, then its r-th
    for a, b in zip(bounds[1:-1], bounds[2:], strict=True):
        np.minimum(d2[: b - a], coef[a:b] @ basis, out=d2[: b - a])
    half = np.multiply(d2, -0.5, dtype=np.float32)
    vals = np.exp(half)
    vals *= half >= -0.5 * cut**2  # beyond the cutoff: exactly 0, whatever the tiling
    h, w = min(height, y1 * ty) - y0 * ty, min(width, x1 * tx) - x0 * tx
    rect = out[y0 * ty : y0 * ty + h, x0 * tx : x0 * tx + w]
    if (h, w) == (ny * ty, nx * tx):
        mass = float(vals.sum())
        if not mass > 0:
            return False
        vals *= np.float32(1.0 / mass)
        _tile_view(rect, ty, tx)[iy[:tiles], ix[:tiles]] = vals.reshape(tiles, ty, tx)
        return True
    # partial tiles at the image's edge: draw the whole tiles, then keep what is inside
    canvas = np.zeros((ny * ty, nx * tx), dtype=np.float32)
    _tile_view(canvas, ty, tx)[iy[:tiles], ix[:tiles]] = vals.reshape(tiles, ty, tx)
    mass = float(canvas[:h, :w].sum())
    if not mass > 0:
        return False
    np.multiply(canvas[:h, :w], np.float32(1.0 / mass), out=rect)
    return True


def _tile_view(rect: np.ndarray, ty: int, tx: int) -> np.ndarray:
    """Writeable view (ny, nx, ty, tx) of the tiles of a (ny * ty, nx * tx) array."""
    s0, s1 = rect.strides
    shape = (rect.shape[0] // ty, rect.shape[1] // tx, ty, tx)
    return np.lib.stride_tricks.as_strided(rect, shape, (ty * s0, tx * s1, s0, s1), writeable=True)


def _normalised_maps(uv, valid, height, width, sigma_x, sigma_y) -> tuple[np.ndarray, np.ndarray]:
    """Sum-normalised maps (T, H, W) float32 and empty (T,) bool of points uv (T, K, 2), valid (T, K)."""
    maps = np.zeros((len(uv), height, width), dtype=np.float32)
    empty = np.ones(len(uv), dtype=bool)
    for t in np.flatnonzero(valid.any(axis=1)):  # frame by frame; vectorised inside a frame
        empty[t] = not _draw(maps[t], uv[t, valid[t], 0], uv[t, valid[t], 1], sigma_x, sigma_y)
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
    out_h, out_w = (height, width) if out_size is None else _check_out_size(out_size)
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
