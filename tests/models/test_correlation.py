"""Correlation1D: the horizontal cost volume, against a direct loop over pixels."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.models import DualEncoder
from mestereo.models.correlation import Correlation1D, correlation_1d


def _loop_reference(left: np.ndarray, right: np.ndarray, d_max: int) -> np.ndarray:
    b, c, h, w = left.shape
    out = np.zeros((b, d_max, h, w))
    for d in range(d_max):
        for x in range(d, w):
            out[:, d, :, x] = (left[:, :, :, x] * right[:, :, :, x - d]).mean(axis=1)
    return out


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 3), st.integers(1, 5), st.integers(1, 4), st.integers(1, 9), st.integers(1, 12),
       st.integers(0, 2**16))
def test_equals_a_loop_over_pixels(b, c, h, w, d_max, seed):
    g = torch.Generator().manual_seed(seed)
    left, right = torch.randn(b, c, h, w, generator=g), torch.randn(b, c, h, w, generator=g)
    got = correlation_1d(left, right, d_max)
    assert got.shape == (b, d_max, h, w)
    np.testing.assert_allclose(got.numpy(), _loop_reference(left.numpy(), right.numpy(), d_max), atol=1e-6)


def test_peaks_at_the_true_shift():
    g = torch.Generator().manual_seed(0)
    # unit feature vectors: by Cauchy-Schwarz a pixel correlates most with itself
    right = torch.nn.functional.normalize(torch.randn(1, 16, 8, 40, generator=g), dim=1)
    left = torch.roll(right, 5, dims=-1)  # every left pixel sits 5 px right of its match
    cost = correlation_1d(left, right, 12)
    assert (cost[..., 12:].argmax(1) == 5).all()  # where every candidate is inside the right view


def test_gradcheck_float64():
    g = torch.Generator().manual_seed(1)
    left = torch.randn(1, 3, 2, 7, dtype=torch.float64, generator=g, requires_grad=True)
    right = torch.randn(1, 3, 2, 7, dtype=torch.float64, generator=g, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: correlation_1d(a, b, 4), (left, right))


def test_module_and_functional_agree_and_keep_dtype():
    left, right = torch.rand(2, 4, 3, 9, dtype=torch.float64), torch.rand(2, 4, 3, 9, dtype=torch.float64)
    out = Correlation1D(3)(left, right)
    assert out.dtype == torch.float64
    torch.testing.assert_close(out, correlation_1d(left, right, 3))


def test_channels_last_features_give_a_channels_last_volume_of_the_same_values():
    left, right = torch.rand(2, 8, 5, 11), torch.rand(2, 8, 5, 11)
    cl = [x.contiguous(memory_format=torch.channels_last) for x in (left, right)]
    out = correlation_1d(*cl, 4)
    assert out.is_contiguous(memory_format=torch.channels_last) and not out.is_contiguous()
    assert correlation_1d(left, right, 4).is_contiguous()
    torch.testing.assert_close(out, correlation_1d(left, right, 4))


@pytest.mark.parametrize("bad", [0, -2, 1.5, True])
def test_bad_max_disparity(bad):
    with pytest.raises(ValueError, match="max_disparity"):
        Correlation1D(bad)
    with pytest.raises(ValueError, match="max_disparity"):
        correlation_1d(torch.rand(1, 1, 2, 2), torch.rand(1, 1, 2, 2), bad)


def test_bad_inputs():
    with pytest.raises(ValueError, match="one shape"):
        correlation_1d(torch.rand(1, 2, 3, 4), torch.rand(1, 2, 3, 5), 2)
    with pytest.raises(ValueError, match="left"):
        correlation_1d(torch.rand(2, 3, 4), torch.rand(2, 3, 4), 2)
    with pytest.raises(TypeError, match="right"):
        correlation_1d(torch.rand(1, 1, 2, 2), torch.ones(1, 1, 2, 2, dtype=torch.int64), 2)


def test_dual_encoder_appends_the_correlation(tiny_encoder_kwargs):
    dual = DualEncoder(1, correlation_levels=[1, 2], max_disparity=40, **tiny_encoder_kwargs).eval()
    plain = DualEncoder(1, **tiny_encoder_kwargs)
    # 40 px of the input: 10 candidates at 1/4, 5 at 1/8
    assert dual.out_channels == tuple(c + extra for c, extra in zip(plain.out_channels, (0, 10, 5, 0, 0)))
    left, right = torch.rand(1, 1, 64, 96), torch.rand(1, 1, 64, 96)
    with torch.no_grad():
        fused = dual(left, right)
        f_l, f_r = dual.left(left), dual.right(right)
    assert [f.shape[1] for f in fused] == list(dual.out_channels)
    channels = f_l[1].shape[1]
    torch.testing.assert_close(fused[1][:, :channels], f_l[1] * f_r[1])
    torch.testing.assert_close(fused[1][:, channels:], correlation_1d(f_l[1], f_r[1], 10))
    torch.testing.assert_close(fused[0], f_l[0] * f_r[0])


def test_dual_encoder_rejects_a_level_it_does_not_have(tiny_encoder_kwargs):
    with pytest.raises(ValueError, match="correlation_levels"):
        DualEncoder(1, correlation_levels=[5], **tiny_encoder_kwargs)
