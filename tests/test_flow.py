import numpy as np
import pytest
from gaze_data_helpers import moving_frames, texture

from gazeattn.flow import (
    FARNEBACK_DEFAULTS,
    dequantise_flow,
    episode_flow,
    farneback,
    farneback_params,
    quantise_flow,
    resize_flow,
)


def _pair(dx: int, dy: int, size: int = 64):
    big = texture(size + 20, size + 20, seed=3)
    a = big[10 : 10 + size, 10 : 10 + size]
    b = big[10 - dy : 10 - dy + size, 10 - dx : 10 - dx + size]  # content moves by (dx, dy)
    return np.repeat(a[..., None], 3, -1), np.repeat(b[..., None], 3, -1)


@pytest.mark.parametrize("dx,dy", [(3, -2), (-1, 2), (0, 0)])
def test_farneback_recovers_a_known_translation(dx, dy):
    a, b = _pair(dx, dy)
    flow = farneback(a, b)
    assert flow.shape == (64, 64, 2) and flow.dtype == np.float32
    inner = flow[16:48, 16:48]
    np.testing.assert_allclose(np.median(inner[..., 0]), dx, atol=0.1)
    np.testing.assert_allclose(np.median(inner[..., 1]), dy, atol=0.1)


def test_float_frames_in_unit_range_give_the_same_flow():
    a, b = _pair(2, 1)
    np.testing.assert_allclose(farneback(a / 255.0, b / 255.0), farneback(a, b), atol=1e-4)


def test_parameters_are_settable_and_checked():
    a, b = _pair(2, 0)
    one_iter = farneback(a, b, iterations=1, winsize=5)
    assert not np.allclose(one_iter, farneback(a, b))
    assert farneback_params({"levels": 2})["levels"] == 2
    assert farneback_params({})["winsize"] == FARNEBACK_DEFAULTS["winsize"] == 15
    with pytest.raises(ValueError, match="unknown parameter.*'window'"):
        farneback(a, b, window=3)
    with pytest.raises(ValueError, match="pyr_scale"):
        farneback(a, b, pyr_scale=1.5)
    with pytest.raises(ValueError, match="shapes differ"):
        farneback(a, b[:32])


def test_episode_flow_is_zero_first_then_pairwise():
    frames = moving_frames(4, 48, 64, dx=2)
    flows = list(episode_flow(frames))
    assert len(flows) == 4
    assert not flows[0].any()
    for t in (1, 2, 3):
        np.testing.assert_array_equal(flows[t], farneback(frames[t - 1], frames[t]))
        assert np.median(flows[t][12:36, 16:48, 0]) == pytest.approx(2.0, abs=0.1)


def test_quantisation_round_trip_and_saturation():
    flow = np.array([[[0.0, 1.0], [-3.2, 7.77]], [[0.0078, -0.0078], [600.0, -600.0]]], np.float32)
    q = quantise_flow(flow)
    assert q.dtype == np.int16
    back = dequantise_flow(q)
    np.testing.assert_allclose(back[:, :1].ravel(), flow[:, :1].ravel(), atol=0.5 / 64)
    np.testing.assert_allclose(back[0, 1], [-3.203125, 7.765625])  # rint(x * 64) / 64
    assert back[1, 1, 0] == pytest.approx(32767 / 64) and back[1, 1, 1] == pytest.approx(-32768 / 64)


def test_resize_flow_rescales_vectors():
    flow = np.zeros((40, 80, 2), np.float32)
    flow[..., 0], flow[..., 1] = 4.0, -2.0
    small = resize_flow(flow, 10, 40)
    assert small.shape == (10, 40, 2)
    np.testing.assert_allclose(small[..., 0], 2.0)  # half the width: half the pixels
    np.testing.assert_allclose(small[..., 1], -0.5)  # a quarter of the height
