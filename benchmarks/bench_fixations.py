"""Fixation maps at 448x448 with 25 gaze points per frame (sigma 16 px, the paper config), on one core.

Ours: `gazeattn.fixations` (nearest-point tiles). Reference: plain NumPy that evaluates every Gaussian on
the full grid, one point at a time, combined by max. Prints maps/s of both, the ratio and the largest
difference between the two maps (ours cuts Gaussians at 4 sigma: below exp(-8) of the peak).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: before numpy loads its BLAS

import time  # noqa: E402

import numpy as np  # noqa: E402

from gazeattn.fixations import episode_fixation_maps, fixation_map  # noqa: E402
from gazeattn.geometry import carla_transform, intrinsics, unproject  # noqa: E402

SIZE, POINTS, SIGMA, FRAMES, REF_FRAMES, CHUNK = 448, 25, 16.0, 400, 6, 32


def gaze_track(frames: int, seed: int = 0) -> np.ndarray:
    """Pixel gaze (frames, 2) like a driver's: fixations of 4-12 frames (2 px tremor), saccades between them."""
    rng = np.random.default_rng(seed)
    track, t = np.empty((frames, 2)), 0
    while t < frames:
        n = int(rng.integers(4, 13))
        track[t : t + n] = SIZE / 2 + rng.normal(0, 50, 2) + rng.normal(0, 2.0, (len(track[t : t + n]), 2))
        t += n
    return np.clip(track, 0, SIZE - 1e-3)


def reference(uv: np.ndarray) -> np.ndarray:
    """Plain per-point full-grid maps (H, W) float64 of one frame's points (N, 2), max-combined, sum 1."""
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    m = np.zeros((SIZE, SIZE))
    for u, v in uv:
        m = np.maximum(m, np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * SIGMA**2)))
    return m / m.sum()


def timed(fn) -> tuple[float, object]:
    """CPU seconds of this (single-threaded) process and the result: fair on a shared machine."""
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def main() -> None:
    track = gaze_track(FRAMES + POINTS)
    uv = np.stack([track[t : t + POINTS] for t in range(FRAMES)])  # each frame's window of 25 points
    valid = np.ones(POINTS, bool)
    t_ref, ref = timed(lambda: [reference(uv[t]) for t in range(REF_FRAMES)])
    ours = [fixation_map(uv[t], valid, SIZE, SIZE, SIGMA) for t in range(REF_FRAMES)]
    diff = max(float(np.abs(ours[t] - ref[t]).max() / ref[t].max()) for t in range(REF_FRAMES))
    # maps are dropped as made, as a consumer writing them out would (fresh memory is not what is timed), and
    # nothing else is done with them: the reference's time is its maps alone too
    t_ours, _ = timed(lambda: [fixation_map(uv[t], valid, SIZE, SIZE, SIGMA).shape for t in range(FRAMES)])

    # the episode path: a camera standing still, the same gaze 20 m ahead; maps in chunks, as prepare does
    K = intrinsics(SIZE, SIZE, 90.0)
    pose = np.repeat(carla_transform([0.0, 0.0, 1.5], [0.0, 0.0, 0.0])[None], len(track), axis=0)
    gaze_world = unproject(track, np.full(len(track), 20.0), pose, K)
    t_ep, _ = timed(
        lambda: [
            episode_fixation_maps(gaze_world[a : a + CHUNK], pose[a : a + CHUNK], K, SIZE, SIZE, SIGMA)[0].shape
            for a in range(0, FRAMES, CHUNK)
        ]
    )

    ref_rate, our_rate = REF_FRAMES / t_ref, FRAMES / t_ours
    print(f"fixation maps {SIZE}x{SIZE}, {POINTS} points, sigma {SIGMA:g} px, one core (CPU time)")
    print(f"  reference (per point, full grid) : {ref_rate:9.1f} maps/s")
    print(f"  fixation_map (one frame a call)  : {our_rate:9.1f} maps/s")
    print(f"  episode_fixation_maps (window 12): {FRAMES / t_ep:9.1f} maps/s ({CHUNK} frames a call, projection included)")
    print(f"  ratio (ours / reference)         : {our_rate / ref_rate:9.1f}x")
    print(f"  max |ours - reference| / peak    : {diff:.2e}")


if __name__ == "__main__":
    main()
