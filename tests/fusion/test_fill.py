"""The edge-aware fill of what no exposure matched, and the fused map's confidence."""

import copy
import gc
import math
import pickle

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo import DisparityFusion
from mestereo.fusion.holes import (
    FillGuide,
    fill_across_exposures,
    fill_holes,
    fused_confidence,
    guided_fill,
    push_pull_fill,
)
from mestereo.fusion.pyramid import pyr_down

NAN = float("nan")


def _two_sides(h=40, w=40, edge=20, hole=(12, 28)):
    """Disparity 2 left of an image edge at column ``edge``, 9 right of it, a hole across the edge."""
    guide = torch.zeros(1, 1, h, w)
    guide[..., edge:] = 1.0
    x = torch.full((1, 1, h, w), 2.0)
    x[..., edge:] = 9.0
    x[..., hole[0] : hole[1]] = NAN
    return x, guide


@given(h=st.integers(1, 20), w=st.integers(1, 20), seed=st.integers(0, 1000), share=st.floats(0.0, 0.9))
@settings(max_examples=30, deadline=None)
def test_valid_pixels_keep_their_values_and_holes_get_finite_ones(h, w, seed, share):
    g = torch.Generator().manual_seed(seed)
    x = 3 + 10 * torch.rand(2, 1, h, w, generator=g)
    x[torch.rand(x.shape, generator=g) < share] = NAN
    out = guided_fill(x, x.isfinite(), torch.rand(2, 3, h, w, generator=g))
    assert out.shape == x.shape and out.isfinite().all()
    known = x.isfinite()
    assert torch.equal(out[known], x[known])
    # a fill is an average of valid values: it stays within their range (per image)
    for b in range(2):
        if known[b].any():
            lo, hi = x[b][known[b]].min(), x[b][known[b]].max()
            assert (out[b] >= lo - 1e-4).all() and (out[b] <= hi + 1e-4).all()
        else:
            assert (out[b] == 0).all()


def test_a_hole_takes_the_value_of_its_side_of_an_image_edge():
    x, guide = _two_sides()
    out = guided_fill(x, x.isfinite(), guide, sigma=0.05)
    torch.testing.assert_close(out[..., 12:20], torch.full_like(out[..., 12:20], 2.0), atol=0.02, rtol=0)
    torch.testing.assert_close(out[..., 20:28], torch.full_like(out[..., 20:28], 9.0), atol=0.02, rtol=0)
    # the plain push-pull blurs across the edge: next to it, both sides are far from their own value
    plain = push_pull_fill(x, x.isfinite())
    assert (plain[..., 19] - 2.0).abs().min() > 1.0 and (plain[..., 20] - 9.0).abs().min() > 1.0


def test_without_edges_it_is_a_smooth_interpolation():
    # a linear ramp with a hole in a flat image: the fill stays close to the ramp (push-pull does the same)
    ramp = torch.linspace(0, 10, 32).expand(32, 32).reshape(1, 1, 32, 32).clone()
    x = ramp.clone()
    x[..., 10:20, 12:20] = NAN
    out = guided_fill(x, x.isfinite(), torch.full((1, 1, 32, 32), 0.5))
    plain = push_pull_fill(x, x.isfinite())
    assert (out - ramp).abs().max() < 1.5 and (plain - ramp).abs().max() < 1.5


def test_a_constant_map_fills_with_its_constant():
    x = torch.full((1, 2, 9, 11), 4.0)
    x[..., 2:6, 3:8] = NAN
    torch.testing.assert_close(guided_fill(x, x.isfinite(), torch.rand(1, 3, 9, 11)), torch.full_like(x, 4.0))


def test_fill_holes_guides_by_the_mean_grey_of_the_exposures():
    x, guide = _two_sides()
    images = guide[:, None].expand(1, 2, 3, 40, 40).clone()
    images[:, 0] *= 0.5  # a darker exposure: the mean grey still has the edge
    out = fill_holes(x, x.isfinite(), images, sigma=0.05)
    torch.testing.assert_close(out, guided_fill(x, x.isfinite(), images.mean(2).mean(1, keepdim=True) * 1.0,
                                                sigma=0.05), atol=0.05, rtol=0)
    torch.testing.assert_close(fill_holes(x, x.isfinite()), push_pull_fill(x, x.isfinite()))


def test_bad_guide_or_sigma():
    x = torch.rand(1, 1, 5, 5)
    with pytest.raises(ValueError, match="guide"):
        guided_fill(x, x.isfinite(), torch.rand(1, 1, 5, 4))
    with pytest.raises(ValueError, match="sigma"):
        guided_fill(x, x.isfinite(), torch.rand(1, 1, 5, 5), sigma=0)


def test_disparity_fusion_fills_edge_aware_from_the_images_of_its_weights():
    x, guide = _two_sides(h=24, w=24, edge=12, hole=(6, 18))
    d = x[:, None].expand(1, 2, 1, 24, 24).clone()
    images = guide[:, None].expand(1, 2, 3, 24, 24).clone()
    fusion = DisparityFusion(fill=True, fill_sigma=0.05, method="median")
    w = fusion.weights(d, images)
    out = fusion.blend(d, w)
    torch.testing.assert_close(out, fill_holes(x, x.isfinite(), images, 0.05))
    assert (out[..., 6:12] - 2).abs().max() < 0.05 and (out[..., 12:18] - 9).abs().max() < 0.05
    # the forward pass is the same; weights made elsewhere (no images known) fall back to the plain fill
    torch.testing.assert_close(fusion(d, images), out)
    torch.testing.assert_close(fusion.blend(d, w.clone()), push_pull_fill(x, x.isfinite()))


def test_fused_confidence_hand_values():
    d = torch.tensor([4.0, 6.0, NAN]).view(1, 3, 1, 1, 1)
    w = torch.tensor([0.75, 0.25, 0.0]).view(1, 3, 1, 1, 1)
    fused = torch.full((1, 1, 1, 1), 4.0)
    expected = 0.75 + 0.25 * math.exp(-0.5 * 4.0)
    assert fused_confidence(d, w, fused).item() == pytest.approx(expected, rel=1e-6)
    assert fused_confidence(d, w, fused, tolerance=2.0).item() == pytest.approx(0.75 + 0.25 * math.exp(-0.5), rel=1e-6)
    # no exposure matched: 0, whatever the fill put there
    none = torch.full((1, 2, 1, 1, 1), NAN)
    assert fused_confidence(none, torch.full_like(none, 0.5), fused).item() == 0.0
    with pytest.raises(ValueError, match="tolerance"):
        fused_confidence(d, w, fused, tolerance=0)


def test_fill_guide_serves_only_the_weights_it_was_given():
    guide, images = FillGuide(), torch.rand(1, 2, 3, 4, 4)
    weights = torch.full((1, 2, 1, 4, 4), 0.5)
    assert guide.images_for(weights, None) is None  # nothing remembered yet
    guide.remember(weights, images)
    assert torch.equal(guide.images_for(weights, None), images)
    assert guide.images_for(weights.clone(), None) is None  # equal values, another tensor
    given = torch.rand(1, 2, 3, 4, 4)
    assert guide.images_for(weights, given) is given  # images passed to the blend win
    for copied in (copy.deepcopy(guide), pickle.loads(pickle.dumps(guide))):
        assert copied.images_for(weights, None) is None  # a copy starts empty
    del weights
    gc.collect()
    assert guide._last[0]() is None  # the guide does not keep the weights alive


def test_a_fusion_blend_fills_with_the_images_of_its_weights_call():
    fusion = DisparityFusion(fill=True)
    g = torch.Generator().manual_seed(3)
    images = torch.rand(1, 2, 3, 16, 16, generator=g)
    d = torch.rand(1, 2, 1, 16, 16, generator=g) * 10
    d[:, :, :, 4:8, 4:8] = float("nan")  # a hole in every exposure
    weights = fusion.weights(d, images)
    # blend without images takes those of the weights call: the same as passing them
    torch.testing.assert_close(fusion.blend(d, weights), fusion.blend(d, weights, images))
    assert fusion.blend(d, weights).isfinite().all()


def test_fill_across_exposures_hand_values():
    # three exposures (rows) of three pixels: pixel 0 has 2 and 6, pixel 1 nothing, pixel 2 has 4 and 8
    d = torch.tensor([[2.0, NAN, 4.0], [NAN, NAN, 8.0], [6.0, NAN, NAN]]).view(1, 3, 1, 1, 3)
    valid = d.isfinite()
    equal = fill_across_exposures(d, valid)
    # the middle exposure: pixel 0 the mean 4 of 2 and 6, pixel 1 (no exposure) pushed and pulled from its
    # neighbours' means 4 and 6, pixel 2 its own 8
    assert equal[0, 1, 0, 0].tolist() == [4.0, 5.0, 8.0]
    w = torch.tensor([[3.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]]).view(1, 3, 1, 1, 3)
    weighted = fill_across_exposures(d, valid, w)
    assert weighted[0, 1, 0, 0, 0].item() == (3 * 2.0 + 1 * 6.0) / 4
    assert weighted[0, 2, 0, 0, 2].item() == 6.0  # the valid ones' weights are all 0: the plain mean of 4 and 8
    assert torch.equal(weighted[valid], d[valid]) and torch.equal(equal[valid], d[valid])
    # equal weights given explicitly: the same maps, bit for bit
    assert torch.equal(fill_across_exposures(d, valid, torch.ones_like(d)), equal)


def _dense_guided_fill(x, valid, guide, sigma):
    """guided_fill as its docstring defines it, every pixel pulled at every level: the push of pyr_down sums, then
    at each finer level the 3 x 3 coarse neighbours (nearest upsampling, shifts of 2 fine pixels, the edge
    repeated) weighted by the spatial Gaussian and exp(-|guide - coarse guide|^2 / 2 sigma^2) + 1e-6."""
    c, k = x.shape[1], guide.shape[1]
    valid = valid.expand_as(x)
    v = valid.to(x.dtype)
    v_any = v.amax(1, keepdim=True)
    levels = [(torch.where(valid, x, torch.zeros_like(x)), v, guide * v_any, v_any, guide)]
    while max(levels[-1][0].shape[-2:]) > 1:
        both = pyr_down(torch.cat(levels[-1], dim=1))
        levels.append((both[:, :c], both[:, c:2 * c], both[:, 2 * c:2 * c + k], both[:, 2 * c + k:2 * c + k + 1],
                       both[:, 2 * c + k + 1:]))
    estimate = est_guide = None
    for n, d, gn, gd, g in reversed(levels):
        has = d > 1e-8
        own = n / torch.where(has, d, torch.ones_like(d))
        own_guide = gn / torch.where(gd > 1e-8, gd, torch.ones_like(gd))
        if estimate is not None:
            h, w = n.shape[-2:]
            up = torch.cat([estimate, est_guide], 1).repeat_interleave(2, -2).repeat_interleave(2, -1)[..., :h, :w]
            total, weight = torch.zeros_like(own), torch.zeros_like(own[:, :1])
            for dy in (-2, 0, 2):
                for dx in (-2, 0, 2):
                    rows = (torch.arange(h) + dy).clamp(0, h - 1)
                    cols = (torch.arange(w) + dx).clamp(0, w - 1)
                    q = up[..., rows, :][..., cols]
                    wt = math.exp(-0.5 * (dy * dy + dx * dx) / 4.0) * (
                        torch.exp(-(g - q[:, c:]).square().sum(1, keepdim=True) / (2 * sigma**2)) + 1e-6)
                    total, weight = total + wt * q[:, :c], weight + wt
            own = torch.where(has, own, total / weight)
        else:
            own = torch.where(has, own, torch.zeros_like(own))
        estimate, est_guide = own, torch.where(gd > 1e-8, own_guide, g)
    return torch.where(valid, x, estimate)


@given(h=st.integers(1, 24), w=st.integers(1, 24), channels=st.integers(1, 2), guides=st.sampled_from([1, 3]),
       share=st.floats(0.0, 1.0), seed=st.integers(0, 1000))
@settings(max_examples=40, deadline=None)
def test_guided_fill_pulls_only_where_needed_and_equals_the_dense_pull(h, w, channels, guides, share, seed):
    g = torch.Generator().manual_seed(seed)
    x = 10 * torch.rand(2, channels, h, w, generator=g, dtype=torch.float64)
    x[torch.rand(x.shape, generator=g) < share] = NAN
    guide = torch.rand(2, guides, h, w, generator=g, dtype=torch.float64)
    want = _dense_guided_fill(x, x.isfinite(), guide, 0.1)
    torch.testing.assert_close(guided_fill(x, x.isfinite(), guide, 0.1), want, rtol=1e-12, atol=1e-12)


def test_gradcheck_guided_fill():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(1, 1, 6, 7, generator=g, dtype=torch.float64)
    valid = torch.rand(1, 1, 6, 7, generator=g) > 0.3
    guide = torch.rand(1, 1, 6, 7, generator=g, dtype=torch.float64)

    def fill(values, colours):
        return guided_fill(values, valid, colours, 0.2)

    assert torch.autograd.gradcheck(fill, (x.requires_grad_(), guide.requires_grad_()))
