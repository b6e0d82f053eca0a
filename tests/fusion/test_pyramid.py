import cv2
import kornia
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo import (
    GaussianPyramid,
    LaplacianPyramid,
    PyramidBlend,
    collapse_laplacian_pyramid,
    gaussian_pyramid,
    laplacian_pyramid,
    pyr_down,
    pyr_up,
    pyramid_blend,
)
from mestereo.fusion.pyramid import max_levels

SIZES = [(1, 1), (1, 6), (5, 1), (2, 2), (3, 3), (5, 7), (16, 16), (17, 20), (33, 31), (64, 97)]


def _hwc(t):
    return t[0].permute(1, 2, 0).numpy()


def _chw(a):
    return torch.from_numpy(np.ascontiguousarray(a)).permute(2, 0, 1)[None]


@pytest.mark.parametrize("size", SIZES)
def test_pyr_down_equals_opencv(size):
    a = np.random.default_rng(1).random((*size, 3)).astype(np.float32)
    ref = cv2.pyrDown(a).reshape((size[0] + 1) // 2, (size[1] + 1) // 2, 3)
    np.testing.assert_allclose(_hwc(pyr_down(_chw(a))), ref, atol=2e-7, rtol=0)


@pytest.mark.parametrize("size", SIZES)
def test_pyr_up_equals_opencv_for_both_target_sizes(size):
    a = np.random.default_rng(2).random((*size, 3)).astype(np.float32)
    h, w = size
    for oh, ow in {(2 * h, 2 * w), (2 * h - 1, 2 * w - 1), (2 * h, 2 * w - 1), (2 * h - 1, 2 * w)}:
        ref = cv2.pyrUp(a, dstsize=(ow, oh)).reshape(oh, ow, 3)
        np.testing.assert_allclose(_hwc(pyr_up(_chw(a), (oh, ow))), ref, atol=2e-7, rtol=0)


def test_pyr_down_equals_kornia_binomial_filter_then_decimation():
    x = torch.rand(2, 3, 21, 34)
    kernel = torch.tensor([1.0, 4.0, 6.0, 4.0, 1.0])
    kernel = (kernel[:, None] * kernel[None, :] / 256.0)[None]
    ref = kornia.filters.filter2d(x, kernel, border_type="reflect")[..., ::2, ::2]
    torch.testing.assert_close(pyr_down(x), ref, atol=1e-6, rtol=0)


def _cv_build_pyramid(a, maxlevel):
    # cv2.buildPyramid is not exposed in Python: it is repeated pyrDown
    pyr = [a]
    for _ in range(maxlevel):
        pyr.append(cv2.pyrDown(pyr[-1]))
    return pyr


def test_gaussian_pyramid_equals_opencv_build_pyramid():
    a = np.random.default_rng(3).random((37, 50, 3)).astype(np.float32)
    levels = max_levels(37, 50)
    ref = _cv_build_pyramid(a, levels - 1)
    ours = gaussian_pyramid(_chw(a))
    assert len(ours) == len(ref) == 6
    for o, r in zip(ours, ref):
        np.testing.assert_allclose(_hwc(o), r.reshape(_hwc(o).shape), atol=3e-7, rtol=0)


@pytest.mark.parametrize(
    ("h", "w", "levels"), [(500, 741, 9), (1, 1, 1), (2, 9, 2), (3, 3, 2), (4, 4, 3), (1024, 7, 3)]
)
def test_max_levels_follows_opencv(h, w, levels):
    assert max_levels(h, w) == levels


@given(h=st.integers(1, 40), w=st.integers(1, 40), levels=st.one_of(st.none(), st.integers(1, 8)))
@settings(max_examples=30, deadline=None)
def test_laplacian_pyramid_collapses_back(h, w, levels):
    x = torch.rand(1, 2, h, w, dtype=torch.float64)
    pyr = laplacian_pyramid(x, levels)
    assert len(pyr) == min(levels or 99, max_levels(h, w))
    torch.testing.assert_close(collapse_laplacian_pyramid(pyr), x)


def test_modules_match_functionals():
    x = torch.rand(2, 3, 30, 41)
    for a, b in zip(GaussianPyramid(4)(x), gaussian_pyramid(x, 4)):
        torch.testing.assert_close(a, b)
    lp = LaplacianPyramid(5)
    torch.testing.assert_close(lp.collapse(lp(x)), x, atol=1e-5, rtol=0)
    imgs, w = torch.rand(2, 3, 1, 30, 41), torch.softmax(torch.rand(2, 3, 1, 30, 41), 1)
    torch.testing.assert_close(PyramidBlend(3)(imgs, w), pyramid_blend(imgs, w, 3))


def test_blend_with_one_level_is_the_weighted_average():
    imgs, w = torch.rand(2, 4, 3, 9, 11), torch.rand(2, 4, 1, 9, 11)
    torch.testing.assert_close(pyramid_blend(imgs, w, levels=1), (imgs * w).sum(1))


def test_blend_matches_opencv_laplacian_blend_recipe():
    # the same blend written with OpenCV's own pyramid functions
    rng = np.random.default_rng(4)
    imgs = rng.random((3, 23, 30, 3)).astype(np.float32)
    w = rng.random((3, 23, 30)).astype(np.float32)
    w /= w.sum(0, keepdims=True)
    nl = max_levels(23, 30)
    res = None
    for k in range(3):
        gi, gw = _cv_build_pyramid(imgs[k], nl - 1), _cv_build_pyramid(w[k], nl - 1)
        li = [gi[i] - cv2.pyrUp(gi[i + 1], dstsize=gi[i].shape[1::-1]) for i in range(nl - 1)] + [gi[-1]]
        terms = [li[i] * gw[i][..., None] for i in range(nl)]
        res = terms if res is None else [r + t for r, t in zip(res, terms)]
    out = res[-1]
    for lvl in reversed(res[:-1]):
        out = lvl + cv2.pyrUp(out, dstsize=lvl.shape[1::-1])
    ours = pyramid_blend(torch.from_numpy(imgs).permute(0, 3, 1, 2)[None], torch.from_numpy(w)[None, :, None])
    np.testing.assert_allclose(_hwc(ours), out, atol=2e-6, rtol=0)


def test_gradcheck_pyramid_ops():
    x = torch.rand(1, 2, 7, 9, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(pyr_down, (x,))
    assert torch.autograd.gradcheck(lambda t: pyr_up(t, (13, 18)), (x,))
    imgs = torch.rand(1, 3, 1, 9, 10, dtype=torch.float64, requires_grad=True)
    w = torch.rand(1, 3, 1, 9, 10, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(pyramid_blend, (imgs, w))


def test_dtype_is_kept():
    for dt in (torch.float32, torch.float64):
        assert pyramid_blend(torch.rand(1, 2, 1, 8, 8, dtype=dt), torch.rand(1, 2, 1, 8, 8, dtype=dt)).dtype == dt


def test_bad_input_is_rejected_with_names():
    with pytest.raises(ValueError, match="images"):
        pyramid_blend(torch.rand(2, 1, 8, 8), torch.rand(2, 1, 8, 8))
    with pytest.raises(ValueError, match="weights"):
        pyramid_blend(torch.rand(1, 2, 1, 8, 8), torch.rand(1, 3, 1, 8, 8))
    with pytest.raises(TypeError, match="floating"):
        pyr_down(torch.ones(1, 1, 4, 4, dtype=torch.int64))
    with pytest.raises(ValueError, match="size"):
        pyr_up(torch.rand(1, 1, 4, 4), (9, 8))
    with pytest.raises(ValueError, match="levels"):
        gaussian_pyramid(torch.rand(1, 1, 4, 4), 0)


def _padded_pyr_down(x):
    # the textbook route: reflect-101 pad by 2, the 5 taps on every even row, then on every even column
    p = x[..., [_fold(i, x.shape[-2]) for i in range(-2, x.shape[-2] + 2)], :]
    p = p[..., [_fold(i, x.shape[-1]) for i in range(-2, x.shape[-1] + 2)]]

    def taps(a, b, c, d, e):
        return torch.add(a, e).add_(torch.add(b, d), alpha=4.0).add_(c, alpha=6.0)

    ho, wo = (x.shape[-2] + 1) // 2, (x.shape[-1] + 1) // 2
    v = taps(*(p[..., k : k + 2 * ho - 1 : 2, :] for k in range(5)))
    return taps(*(v[..., k : k + 2 * wo - 1 : 2] for k in range(5))).mul_(1.0 / 256.0)


def _fold(i, n):
    period = max(2 * (n - 1), 1)
    i %= period
    return period - i if i >= n else i


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**31 - 1))
def test_pyr_down_without_a_padded_copy_equals_the_padded_route_bit_for_bit(h, w, seed):
    x = torch.rand(2, 3, h, w, generator=torch.Generator().manual_seed(seed))
    assert torch.equal(pyr_down(x), _padded_pyr_down(x))
    assert torch.equal(pyr_down(x.double()), _padded_pyr_down(x.double()))
