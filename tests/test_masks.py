"""Hard, soft and baseline masks: the paper's equations by hand, dtypes, layouts, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gazeattn import masks

ATT = np.array([[0.0, 1.0], [2.0, 4.0]])  # rescaled by its max: [[0, .25], [.5, 1]]


def image(value=200, dtype=np.uint8):
    return np.full((2, 2, 3), value, dtype=dtype)


def test_hard_by_hand():
    out = masks.hard(image(), ATT)
    assert out.dtype == np.uint8 and out.shape == (2, 2, 3)
    np.testing.assert_array_equal(out[..., 0], [[0, 50], [100, 200]])
    assert (out[..., 0] == out[..., 2]).all()


def test_soft_by_hand():
    # M_soft = lam I + (1 - lam) I F; lam = 0.5: 200 * (0.5 + 0.5 F)
    np.testing.assert_array_equal(masks.soft(image(), ATT, 0.5)[..., 1], [[100, 125], [150, 200]])
    # lam = 0.3 and a float image: exactly 0.3 I + 0.7 I F
    img = np.arange(12, dtype=np.float32).reshape(2, 2, 3) / 11
    f = (ATT / 4.0)[..., None]
    np.testing.assert_allclose(masks.soft(img, ATT, 0.3), 0.3 * img + 0.7 * img * f, rtol=1e-6)
    # lam = 1 keeps the image, lam = 0 is the hard mask
    np.testing.assert_array_equal(masks.soft(image(), ATT, 1.0), image())
    np.testing.assert_array_equal(masks.soft(image(), ATT, 0.0), masks.hard(image(), ATT))


def test_baseline_uses_the_mean_map_rescaled():
    g = np.array([[0.1, 0.2], [0.3, 0.4]])
    np.testing.assert_array_equal(masks.baseline(image(100), g)[..., 0], [[25, 50], [75, 100]])


def test_uint8_is_rounded_and_float_dtype_kept():
    # 255 * 0.25 = 63.75 -> 64; 255 * 0.5 = 127.5 -> 128 (half to even)
    np.testing.assert_array_equal(masks.hard(image(255), ATT)[..., 0], [[0, 64], [128, 255]])
    for dtype in (np.float32, np.float64):
        out = masks.hard(image(0.5, dtype), ATT)
        assert out.dtype == dtype
        np.testing.assert_allclose(out[..., 0], 0.5 * ATT / 4.0)


def test_zero_attention_stays_zero_without_nan():
    out = masks.hard(image(), np.zeros((2, 2)))
    assert (out == 0).all()
    soft = masks.soft(image(0.8, np.float32), np.zeros((2, 2)), 0.25)
    assert np.isfinite(soft).all()
    np.testing.assert_allclose(soft, 0.2, rtol=1e-6)


def test_scaling_the_attention_changes_nothing():
    img = np.random.default_rng(0).integers(0, 256, (5, 7, 3)).astype(np.uint8)
    att = np.random.default_rng(1).random((5, 7))
    np.testing.assert_array_equal(masks.soft(img, att, 0.4), masks.soft(img, 1e-3 * att, 0.4))


def test_torch_batched_rescales_each_image_by_its_own_max():
    img = torch.full((2, 3, 2, 2), 200, dtype=torch.uint8)
    att = torch.tensor(np.stack([ATT, 10 * ATT]))
    out = masks.hard(img, att)
    assert out.dtype == torch.uint8 and out.shape == (2, 3, 2, 2)
    assert (out[0] == out[1]).all()
    assert out[1, 2].tolist() == [[0, 50], [100, 200]]
    # one (H, W) map masks the whole batch
    assert (masks.baseline(img, torch.tensor(ATT)) == out).all()


def test_torch_matches_numpy_and_keeps_float_dtype():
    rng = np.random.default_rng(2)
    img = rng.random((6, 5, 3)).astype(np.float32)
    att = rng.random((6, 5))
    want = masks.soft(img, att, 0.35)
    got = masks.soft(torch.from_numpy(img).permute(2, 0, 1), torch.from_numpy(att), 0.35)
    assert got.dtype == torch.float32 and got.shape == (3, 6, 5)
    np.testing.assert_allclose(got.permute(1, 2, 0).numpy(), want, rtol=1e-6)
    half = masks.hard(torch.ones(1, 3, 6, 5, dtype=torch.float64), torch.from_numpy(att)[None])
    assert half.dtype == torch.float64


@pytest.mark.parametrize("dtype", [np.uint8, np.float32, np.float64])
def test_numpy_batch_equals_its_images_one_by_one(dtype):
    rng = np.random.default_rng(3)
    imgs = rng.integers(0, 256, (4, 5, 7, 3)).astype(dtype)
    if dtype != np.uint8:
        imgs /= 255
    att = rng.integers(0, 256, (4, 5, 7)).astype(np.uint8)
    att[2] = 0  # a zero map stays zero, also in a batch
    for mask, args in ((masks.hard, ()), (masks.soft, (0.3,))):
        got = mask(imgs, att, *args)
        assert got.dtype == dtype and got.shape == imgs.shape
        for j in range(4):  # bit for bit: each image rescaled by its own maximum
            np.testing.assert_array_equal(got[j], mask(imgs[j], att[j], *args))
    g = rng.random((5, 7))  # one map for the whole batch
    got = masks.baseline(imgs, g)
    for j in range(4):
        np.testing.assert_array_equal(got[j], masks.baseline(imgs[j], g))


def test_out_receives_the_result_also_in_place():
    rng = np.random.default_rng(4)
    img = rng.random((3, 5, 7, 3)).astype(np.float32)
    att = rng.random((3, 5, 7))
    want = masks.soft(img, att, 0.25)
    out = np.empty_like(img)
    assert masks.soft(img, att, 0.25, out=out) is out
    np.testing.assert_array_equal(out, want)
    same = img.copy()
    assert masks.soft(same, att, 0.25, out=same) is same  # in place
    np.testing.assert_array_equal(same, want)
    u8 = (img * 255).astype(np.uint8)
    out8 = np.empty_like(u8)
    np.testing.assert_array_equal(masks.hard(u8, att, out=out8), masks.hard(u8, att))
    t = torch.from_numpy(img[0]).permute(2, 0, 1)
    tout = torch.empty_like(t)
    assert masks.hard(t, torch.from_numpy(att[0]), out=tout) is tout
    torch.testing.assert_close(tout, masks.hard(t, torch.from_numpy(att[0])))
    # torch, batched and in place (the loader's path on the device): bit for bit NumPy's values
    tb = torch.from_numpy(img.copy()).permute(0, 3, 1, 2)
    assert masks.soft(tb, torch.from_numpy(att.astype(np.float32)), 0.25, out=tb) is tb
    assert torch.equal(tb, torch.from_numpy(masks.soft(img, att.astype(np.float32), 0.25)).permute(0, 3, 1, 2))
    # a uint8 image into a float out is rounded, as into a uint8 one (NumPy and torch alike)
    u8t = torch.from_numpy(u8).permute(0, 3, 1, 2)
    fout = torch.empty(u8t.shape)
    masks.hard(u8t, torch.from_numpy(att), out=fout)
    assert torch.equal(fout, masks.hard(u8t, torch.from_numpy(att)).float())
    np.testing.assert_array_equal(masks.hard(u8, att, out=np.empty(u8.shape, np.float32)), masks.hard(u8, att))


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: masks.hard(image(), np.ones((3, 2))), "attention"),
        (lambda: masks.soft(image(), ATT, 1.5), "lam"),
        (lambda: masks.soft(image(), ATT, -0.1), "lam"),
        (lambda: masks.hard(image().astype(np.int32), ATT), "image"),
        (lambda: masks.hard(np.zeros((2, 2)), ATT), "image"),
        (lambda: masks.hard([[1, 2]], ATT), "image"),
        (lambda: masks.hard(torch.zeros(2, 3, 2, 2), torch.zeros(3, 2, 2)), "attention"),
        (lambda: masks.hard(torch.zeros(3, 2), torch.zeros(3, 2)), "image"),
        (lambda: masks.hard(np.zeros((2, 2, 2, 3)), np.zeros((3, 2, 2))), "attention"),
        (lambda: masks.hard(image(), ATT, out=np.zeros((2, 2, 2))), "out"),
        (lambda: masks.hard(image(), ATT, out=torch.zeros(2, 2, 3)), "out"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
