"""The no-autograd routes of the matching network's functions against their autograd routes and loops."""

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.geometry.warp import warp_right_to_left
from mestereo.models.convex_upsample import ConvexUpsample, convex_upsample
from mestereo.models.correlation import band_products, correlation_1d
from mestereo.models.refinement import _gathered_warp_cost, warp_cost


def _band_loop(left: np.ndarray, right: np.ndarray, low: int, high: int) -> np.ndarray:
    b, c, h, w = left.shape
    out = np.zeros((b, high - low + 1, h, w))
    for k, e in enumerate(range(low, high + 1)):
        for x in range(w):
            if 0 <= x - e < w:
                out[:, k, :, x] = (left[:, :, :, x] * right[:, :, :, x - e]).sum(axis=1)
    return out


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 2), st.integers(1, 4), st.integers(1, 3), st.integers(1, 11), st.integers(-12, 12),
       st.integers(0, 9), st.sampled_from([8, 1 << 22]), st.integers(0, 2**16))
def test_band_products_equal_a_loop(b, c, h, w, low, span, budget, seed):
    g = torch.Generator().manual_seed(seed)
    left, right = (torch.randn(b, c, h, w, generator=g, dtype=torch.float64) for _ in range(2))
    got = band_products(left, right, low, low + span, budget=budget)
    np.testing.assert_allclose(got.numpy(), _band_loop(left.numpy(), right.numpy(), low, low + span), atol=1e-12)


def test_correlation_inference_route_equals_the_autograd_route():
    g = torch.Generator().manual_seed(0)
    left = torch.randn(2, 8, 5, 37, generator=g, dtype=torch.float64)
    right = torch.randn(2, 8, 5, 37, generator=g, dtype=torch.float64)
    with torch.no_grad():
        fast = correlation_1d(left, right, 12)
    slow = correlation_1d(left.requires_grad_(), right, 12)
    assert fast.is_contiguous() and slow.requires_grad
    torch.testing.assert_close(fast, slow.detach(), atol=1e-12, rtol=0)


def _warp_reference(left, right, disparity, radius):
    return torch.stack([(left * warp_right_to_left(right, disparity + k)[0]).mean(1)
                        for k in range(-radius, radius + 1)], 1)


@settings(max_examples=20, deadline=None)
@given(st.integers(1, 2), st.integers(1, 5), st.integers(1, 6), st.integers(2, 30), st.floats(0.5, 60.0),
       st.floats(-20.0, 5.0), st.integers(0, 3), st.integers(0, 2**16))
def test_warp_cost_inference_route_equals_bilinear_warps(b, c, h, w, scale, offset, radius, seed):
    g = torch.Generator().manual_seed(seed)
    left, right = (torch.randn(b, c, h, w, generator=g, dtype=torch.float64) for _ in range(2))
    disparity = torch.rand(b, 1, h, w, generator=g, dtype=torch.float64) * scale + offset
    disparity[..., 0, 0] = 2.0  # an integer: the two taps' boundary
    with torch.no_grad():
        got = warp_cost(left, right, disparity, radius)
        strips = _gathered_warp_cost(left, right, disparity, radius, budget=16)  # many small chunks
    want = _warp_reference(left, right, disparity, radius)
    torch.testing.assert_close(got, want, atol=1e-10, rtol=0)
    torch.testing.assert_close(strips, want, atol=1e-10, rtol=0)


def test_warp_cost_keeps_the_autograd_route_when_gradients_are_wanted():
    g = torch.Generator().manual_seed(1)
    left = torch.randn(1, 3, 2, 9, generator=g, dtype=torch.float64, requires_grad=True)
    right = torch.randn(1, 3, 2, 9, generator=g, dtype=torch.float64)
    disparity = torch.rand(1, 1, 2, 9, generator=g, dtype=torch.float64) * 4
    out = warp_cost(left, right, disparity, 1)
    assert out.requires_grad
    torch.testing.assert_close(out, _warp_reference(left, right, disparity, 1))


def test_convex_upsampling_inference_route_equals_the_autograd_route():
    g = torch.Generator().manual_seed(2)
    x = torch.randn(2, 3, 5, 7, generator=g, dtype=torch.float64)
    for factor in (2, 4):
        mask = torch.randn(2, 9 * factor**2, 5, 7, generator=g, dtype=torch.float64) * 3
        with torch.no_grad():
            fast = convex_upsample(x, mask, factor)
        slow = convex_upsample(x, mask.requires_grad_(), factor)
        torch.testing.assert_close(fast, slow.detach(), atol=1e-12, rtol=0)


def test_convex_upsample_module_inference_equals_training_route():
    torch.manual_seed(3)
    up = ConvexUpsample(6, 2, hidden=8).double()
    torch.nn.init.normal_(up.mask[-1].weight)  # a mask that is not the box filter it starts as
    disparity = torch.rand(1, 1, 4, 6, dtype=torch.float64) * 5
    features = torch.randn(1, 6, 4, 6, dtype=torch.float64)
    slow = up(disparity, features)  # the parameters need gradients
    with torch.no_grad():
        fast = up(disparity, features)
    assert slow.requires_grad
    torch.testing.assert_close(fast, slow.detach(), atol=1e-12, rtol=0)


def test_instance_norm_of_the_matching_head_equals_torch_and_keeps_the_layout():
    from mestereo.models.matching_head import _instance_norm

    g = torch.Generator().manual_seed(4)
    x = torch.randn(2, 5, 6, 7, generator=g, dtype=torch.float64) * 3 + 1
    want = torch.nn.functional.instance_norm(x)
    for layout in (torch.contiguous_format, torch.channels_last):
        with torch.no_grad():
            got = _instance_norm(x.contiguous(memory_format=layout))
        assert got.is_contiguous(memory_format=layout)
        torch.testing.assert_close(got, want, atol=1e-10, rtol=0)
