"""Fixation maps: hand-checked values, max-combine, cutoff, window clipping, episode path, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import gazeattn.fixations as fx
from gazeattn.fixations import (
    episode_fixation_maps,
    episode_gaze_uv,
    fixation_map,
    fixation_points,
    mean_fixation_map,
)
from gazeattn.geometry import carla_transform, intrinsics, project


def brute_force(uv, height, width, sx, sy=None):
    """Max of Gaussians on the full grid at pixel centres, cut at 4 sigma, sum 1 (float64)."""
    sy = sx if sy is None else sy
    yy, xx = np.mgrid[0:height, 0:width] + 0.5
    d2 = np.full((height, width), np.inf)
    for u, v in uv:
        d2 = np.minimum(d2, ((xx - u) / sx) ** 2 + ((yy - v) / sy) ** 2)
    m = np.where(d2 <= 16.0, np.exp(-0.5 * d2), 0.0)
    return m / m.sum()


def test_single_point_hand_checked_values():
    # a point at the centre of pixel (row 3, col 5); sigma 1
    m = fixation_map(np.array([[5.5, 3.5]]), np.array([True]), 8, 10, 1.0)
    assert m.shape == (8, 10) and m.dtype == np.float32
    assert m.sum() == pytest.approx(1.0, abs=1e-6)
    assert np.unravel_index(m.argmax(), m.shape) == (3, 5)
    assert m[3, 6] / m[3, 5] == pytest.approx(np.exp(-0.5), rel=1e-6)
    assert m[4, 6] / m[3, 5] == pytest.approx(np.exp(-1.0), rel=1e-6)
    assert m[1, 5] / m[3, 5] == pytest.approx(np.exp(-2.0), rel=1e-6)
    # normalisation constant: the sum of exp(-d^2/2) over the pixels within 4 sigma
    yy, xx = np.mgrid[0:8, 0:10] + 0.5
    d2 = (xx - 5.5) ** 2 + (yy - 3.5) ** 2
    assert m[3, 5] == pytest.approx(1.0 / np.exp(-0.5 * d2[d2 <= 16]).sum(), rel=1e-6)


def test_max_combine_not_sum():
    # two points 2 px apart, sigma 2: midway the max is exp(-1/8) of the peak; a sum would exceed the peak
    uv = np.array([[10.5, 10.5], [12.5, 10.5]])
    m = fixation_map(uv, np.ones(2, bool), 21, 23, 2.0)
    assert m[10, 11] / m[10, 10] == pytest.approx(np.exp(-1 / 8), rel=1e-6)
    assert m[10, 10] == pytest.approx(m[10, 12], rel=1e-6)
    assert m.max() == pytest.approx(m[10, 10], rel=1e-6)


def test_cutoff_at_four_sigma_is_exactly_zero():
    m = fixation_map(np.array([[20.5, 20.5]]), np.array([True]), 41, 41, 2.0)
    yy, xx = np.mgrid[0:41, 0:41] + 0.5
    d2 = ((xx - 20.5) ** 2 + (yy - 20.5) ** 2) / 4.0
    assert (m[d2 > 16] == 0).all() and (m[d2 <= 16] > 0).all()


@pytest.mark.parametrize("tile", [fx.TILE, (4, 8)])
@pytest.mark.parametrize("layout", ["spread", "clustered", "duplicates", "borders"])
def test_equals_brute_force_nearest_point(layout, tile, monkeypatch):
    monkeypatch.setattr(fx, "TILE", tile)
    rng = np.random.default_rng(7)
    h, w, n = 70, 90, 25
    if layout == "spread":
        uv = rng.uniform(0, 1, (n, 2)) * [w, h]
    elif layout == "clustered":
        uv = np.array([45.0, 35.0]) + rng.normal(0, 1.5, (n, 2))
    elif layout == "duplicates":
        uv = np.repeat(rng.uniform(10, 60, (5, 2)), 5, axis=0)
    else:
        uv = np.array([[0.0, 0.0], [w - 1e-3, h - 1e-3], [0.2, h - 0.5], [w - 0.3, 1.0]] * 6 + [[45.0, 35.0]])
    m = fixation_map(uv, np.ones(len(uv), bool), h, w, 3.0)
    np.testing.assert_allclose(m, brute_force(uv, h, w, 3.0), rtol=1e-5, atol=1e-9)


def test_tiling_does_not_change_the_map(monkeypatch):
    rng = np.random.default_rng(3)
    uv = rng.uniform(0, 1, (25, 2)) * [61, 53]
    valid = rng.uniform(size=25) < 0.8
    first = fixation_map(uv, valid, 53, 61, 2.5)
    monkeypatch.setattr(fx, "TILE", (4, 8))
    np.testing.assert_allclose(fixation_map(uv, valid, 53, 61, 2.5), first, rtol=1e-5, atol=1e-9)


def test_empty_and_nan_points():
    uv = np.array([[3.0, 4.0], [np.nan, 2.0]])
    empty = fixation_map(uv, np.array([False, True]), 8, 8, 1.0)
    assert empty.dtype == np.float32 and not empty.any()
    only_valid = fixation_map(uv, np.array([True, True]), 8, 8, 1.0)
    np.testing.assert_array_equal(only_valid, fixation_map(uv[:1], np.array([True]), 8, 8, 1.0))


def test_fixation_points_rounds_to_the_containing_pixel():
    uv = np.array([[2.9, 1.1], [0.0, 0.0], [7.99, 5.5], [8.0, 1.0], [-0.1, 2.0], [np.nan, 1.0], [4.0, 4.0]])
    valid = np.array([True, True, True, True, True, True, False])
    pts = fixation_points(uv, valid, 6, 8)
    assert pts.dtype == np.bool_ and pts.shape == (6, 8)
    assert sorted(zip(*np.nonzero(pts), strict=True)) == [(0, 0), (1, 2), (5, 7)]
    batch = fixation_points(np.stack([uv, uv[::-1]]), np.stack([valid, valid[::-1]]), 6, 8)
    assert batch.shape == (2, 6, 8) and (batch[0] == pts).all() and (batch[1] == pts).all()


def _moving_episode(n=6, size=64):
    K = intrinsics(size, size, 90.0)
    poses = carla_transform(np.stack([np.zeros(n), 0.5 * np.arange(n), np.full(n, 1.5)], 1), np.zeros((n, 3)))
    gaze = np.stack([np.full(n, 20.0), 0.7 * np.arange(n) - 1.0, np.full(n, 1.0)], 1)
    return gaze, poses, K


def test_episode_gaze_uv_uses_frame_t_camera_and_clips_the_window():
    gaze, poses, K = _moving_episode()
    gaze[3] = np.nan
    uv, valid = episode_gaze_uv(gaze, poses, K, 64, 64, window=2)
    assert uv.shape == (6, 5, 2) and valid.shape == (6, 5)
    for t in range(6):
        for j in range(5):
            s = t + j - 2
            if s < 0 or s >= 6 or s == 3:
                assert not valid[t, j]
                continue
            want, ok = project(gaze[s : s + 1], poses[t], K, 64, 64)
            assert valid[t, j] == ok[0]
            np.testing.assert_allclose(uv[t, j], want[0], atol=1e-9)
    assert valid[0, :2].sum() == 0 and valid[5, 3:].sum() == 0 and valid[2, 2]


def test_episode_maps_match_single_frame_maps_and_scale_with_out_size():
    gaze, poses, K = _moving_episode()
    gaze[0] = np.nan
    uv, valid = episode_gaze_uv(gaze, poses, K, 64, 64, window=1)
    maps, empty = episode_fixation_maps(gaze, poses, K, 64, 64, sigma=2.0, window=1)
    assert maps.shape == (6, 64, 64) and maps.dtype == np.float32 and empty.dtype == np.bool_
    for t in range(6):
        np.testing.assert_array_equal(maps[t], fixation_map(uv[t], valid[t], 64, 64, 2.0))
        assert empty[t] == (not valid[t].any())
        if not empty[t]:
            assert maps[t].sum() == pytest.approx(1.0, abs=1e-5)
    small, _ = episode_fixation_maps(gaze, poses, K, 64, 64, sigma=2.0, window=1, out_size=(16, 32))
    assert small.shape == (6, 16, 32)
    t = 3
    ref = brute_force(uv[t][valid[t]] * [0.5, 0.25], 16, 32, 2.0 * 0.5, 2.0 * 0.25)
    np.testing.assert_allclose(small[t], ref, rtol=1e-5, atol=1e-8)


def test_all_empty_episode():
    gaze, poses, K = _moving_episode()
    maps, empty = episode_fixation_maps(np.full_like(gaze, np.nan), poses, K, 64, 64, 2.0, window=2)
    assert empty.all() and not maps.any()


def test_mean_fixation_map_skips_empty_frames():
    a = np.zeros((2, 3), np.float32)
    a[0, 0] = 1.0
    b = np.zeros((2, 3), np.float32)
    b[1, 2] = 0.5
    b[0, 0] = 0.5
    junk = np.full((2, 3), 7.0, np.float32)
    g = mean_fixation_map(np.stack([a, junk, b]), np.array([False, True, False]))
    np.testing.assert_allclose(g, [[0.75, 0, 0], [0, 0, 0.25]], atol=1e-7)
    assert g.dtype == np.float32
    with pytest.raises(ValueError, match="empty"):
        mean_fixation_map(np.stack([a, b]), np.array([True, True]))


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: fixation_map(np.zeros((2, 2)), np.ones(2, bool), 8, 8, -1.0), "sigma"),
        (lambda: fixation_map(np.zeros((2, 2)), np.ones(2, bool), 8, 8, 0.0), "sigma"),
        (lambda: fixation_map(np.zeros((2, 3)), np.ones(2, bool), 8, 8, 1.0), "uv"),
        (lambda: fixation_map(np.zeros((2, 2)), np.ones(3, bool), 8, 8, 1.0), "valid"),
        (lambda: fixation_map(np.zeros((2, 2)), np.ones(2), 8, 8, 1.0), "valid"),
        (lambda: fixation_map(np.zeros((2, 2)), np.ones(2, bool), 0, 8, 1.0), "height"),
        (lambda: fixation_map(np.zeros((2, 2)), np.ones(2, bool), 8, 8.5, 1.0), "width"),
        (lambda: fixation_points(np.zeros(2), np.ones(2, bool), 8, 8), "uv"),
        (lambda: episode_gaze_uv(np.zeros((4, 2)), np.zeros((4, 4, 4)), np.eye(3), 8, 8), "gaze_world"),
        (lambda: episode_gaze_uv(np.zeros((4, 3)), np.zeros((3, 4, 4)), np.eye(3), 8, 8), "cam_to_world"),
        (lambda: episode_gaze_uv(np.zeros((4, 3)), np.zeros((4, 4, 4)), np.eye(3), 8, 8, window=-1), "window"),
        (lambda: episode_fixation_maps(np.zeros((4, 3)), np.zeros((4, 4, 4)), np.eye(3), 8, 8, -2.0), "sigma"),
        (lambda: episode_fixation_maps(*_moving_episode(), 64, 64, 2.0, out_size=(16,)), "out_size"),
        (lambda: episode_fixation_maps(*_moving_episode(), 64, 64, 2.0, out_size=(16, 0)), "out_size"),
        (lambda: mean_fixation_map(np.zeros((3, 4)), np.zeros(3, bool)), "maps"),
        (lambda: mean_fixation_map(np.zeros((3, 4, 4)), np.zeros(2, bool)), "empty"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
