import re
import sys

import numpy as np
import pytest
import torch
from hydra.utils import instantiate

from mestereo.config import compose
from mestereo.metrics import depth_metrics
from mestereo.stereo import SGBMStereo, auto_num_disparities

SHIFT = 6
H, W = 40, 80


@pytest.fixture
def pair():
    """A random texture seen by the right camera shifted by SHIFT px: right(x - SHIFT) = left(x)."""
    texture = torch.rand(1, 3, H, W + SHIFT)
    return torch.stack([texture[..., :W], texture[..., SHIFT:SHIFT + W]], dim=1)


def near_shift(x):
    return ((x - SHIFT).abs() <= 0.5).float().mean().item()


def test_smoke_shapes_dtype(pair):
    out = SGBMStereo(num_disparities=16)(pair.double().repeat(2, 1, 1, 1, 1))
    assert out.shape == (2, 1, H, W) and out.dtype == torch.float64
    torch.testing.assert_close(out[0], out[1], equal_nan=True)


def test_recovers_known_shift_and_occluded_border_is_nan(pair):
    disparity = SGBMStereo(num_disparities=16, pad_border=False)(pair)[0, 0]
    assert near_shift(disparity[3:-3, 16 + 3 : -3]) > 0.97
    # OpenCV's invalid strip: the first num_disparities columns, the occluded x < SHIFT among them
    assert torch.isnan(disparity[:, :16]).all()
    assert not torch.isnan(disparity[3:-3, 16 + 3 : -3]).any()


def test_padded_border_is_matched(pair):
    disparity = SGBMStereo(num_disparities=16)(pair)[0, 0]
    assert near_shift(disparity[3:-3, SHIFT + 3 :]) > 0.97  # the strip x in [SHIFT, 16) included
    occluded = disparity[:, :SHIFT]  # no match in the right view: NaN or the plane's disparity carried over
    assert (torch.isnan(occluded) | ((occluded - SHIFT).abs() <= 1)).float().mean() > 0.8


def test_right_disparity(pair):
    sgbm = SGBMStereo(num_disparities=16, pad_border=False)
    right = sgbm.right_disparity(pair)[0, 0]
    assert near_shift(right[3:-3, 3 : W - 16 - 3]) > 0.97
    assert torch.isnan(right[:, W - 16 :]).all()  # right pixels x >= W - SHIFT see no left pixel
    out = sgbm.match(pair)
    assert set(out) == {"disparity", "disparity_right"}
    torch.testing.assert_close(out["disparity_right"][0, 0], right, equal_nan=True)
    torch.testing.assert_close(out["disparity"], sgbm(pair), equal_nan=True)


def test_min_disparity_colour_and_modes():
    shift = 21
    texture = torch.rand(1, 3, H, W + shift)
    pair = torch.stack([texture[..., :W], texture[..., shift : shift + W]], dim=1)
    for kwargs in ({}, {"color": True}, {"mode": "sgbm"}, {"mode": "hh"}):
        disparity = SGBMStereo(num_disparities=16, min_disparity=16, **kwargs)(pair)[0, 0]
        assert ((disparity[3:-3, 40:-3] - shift).abs() <= 0.5).float().mean() > 0.95, kwargs


def test_no_gradient_device_and_values(pair):
    pair = pair.clone().requires_grad_()
    out = SGBMStereo(num_disparities=16)(pair)
    assert not out.requires_grad and out.device == pair.device
    finite = out[torch.isfinite(out)]
    assert (finite >= 0).all() and (finite < 16).all()
    assert torch.equal(finite * 16, (finite * 16).round())  # OpenCV's 1/16 px steps


def test_default_penalties():
    assert SGBMStereo().penalties() == (8 * 25, 32 * 25)
    assert SGBMStereo(block_size=3, color=True).penalties() == (8 * 27, 32 * 27)
    assert SGBMStereo(p1=1000).penalties() == (1000, 1001)


def test_auto_num_disparities():
    assert auto_num_disparities(741) == 96  # the motorcycle sample
    assert auto_num_disparities(80) == 16 and auto_num_disparities(129) == 32
    assert SGBMStereo().range_for(741) == 96 and SGBMStereo(num_disparities=64).range_for(741) == 64


def test_exceptions(pair):
    with pytest.raises(ValueError, match="pair must have shape"):
        SGBMStereo()(pair[:, 0])
    with pytest.raises(ValueError, match=r"pair must have shape .*got shape \(1, 2, 1, 40, 80\)"):
        SGBMStereo()(pair[:, :, :1])
    with pytest.raises(ValueError, match=r"pair must hold finite values in \[0.0, 1.0\]"):
        SGBMStereo()(pair * 2)
    with pytest.raises(TypeError, match="pair must be a floating-point"):
        SGBMStereo()((pair * 255).to(torch.uint8))
    with pytest.raises(ValueError, match="pair width 20 must exceed"):
        SGBMStereo(num_disparities=32, pad_border=False)(pair[..., :20])
    for kwargs, message in [
        ({"num_disparities": 24}, "multiple of 16"), ({"block_size": 4}, "odd"),
        ({"mode": "bm"}, "mode must be"), ({"p1": 100, "p2": 50}, "p2 must be greater"),
        ({"uniqueness_ratio": -1}, "uniqueness_ratio"), ({"p2": 150}, "p2 must be greater"),
    ]:
        with pytest.raises(ValueError, match=message):
            SGBMStereo(**kwargs)


def test_missing_opencv_names_the_extra(pair, monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(ImportError, match=r"mestereo\[cv\]"):
        SGBMStereo(num_disparities=16)(pair)


def test_tiny_images_run():
    out = SGBMStereo()(torch.rand(1, 2, 3, 1, 1))
    assert out.shape == (1, 1, 1, 1)


def test_motorcycle_sample_is_reasonable():
    from skimage.data import stereo_motorcycle

    left, right, gt = stereo_motorcycle()
    pair = torch.stack([torch.from_numpy(left), torch.from_numpy(right)]).permute(0, 3, 1, 2)[None] / 255.0
    m = depth_metrics(SGBMStereo()(pair.float()), torch.from_numpy(gt)[None, None])
    # Measured 1.01 px and 0.128 (holes counted as bad); the bounds catch a broken conversion or border.
    assert m["epe"].item() < 1.3 and m["bad2"].item() < 0.16 and m["density"].item() > 0.9


def direct_opencv_wls(left, right, num, lam, sigma):
    """SGBM + OpenCV's WLS filter called by hand on uint8 views, as a user of OpenCV alone would; px, NaN holes."""
    import cv2

    left_matcher = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=num, blockSize=5, P1=200, P2=800, disp12MaxDiff=1, preFilterCap=63,
        uniquenessRatio=10, speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    right_matcher = cv2.ximgproc.createRightMatcher(left_matcher)
    wls = cv2.ximgproc.createDisparityWLSFilter(left_matcher)
    wls.setLambda(lam)
    wls.setSigmaColor(sigma)
    fixed = wls.filter(left_matcher.compute(left, right), left,
                       disparity_map_right=right_matcher.compute(right, left))
    disparity = fixed.astype(np.float32) / 16
    # OpenCV's invalid marker, and the filter's int16 saturation (32767: 2047.9 px, far beyond the range)
    disparity[(fixed < 0) | (fixed >= num * 16)] = np.nan
    return torch.from_numpy(disparity)


def test_wls_matches_a_direct_opencv_call():
    texture = np.random.default_rng(0).integers(0, 256, (48, 120), dtype=np.uint8)
    texture[20:30, 40:70] = 128  # a flat patch SGBM leaves as holes, so the filter has something to fill
    left, right = np.ascontiguousarray(texture[:, :96]), np.ascontiguousarray(texture[:, 7:103])
    # grey views as RGB: the 8-bit conversion inside gives back exactly these values
    pair = torch.from_numpy(np.stack([left, right])).float().div(255)[None, :, None].expand(1, 2, 3, 48, 96)
    for lam, sigma in ((8000.0, 1.5), (500.0, 0.8)):
        sgbm = SGBMStereo(num_disparities=16, pad_border=False, wls=True, wls_lambda=lam, wls_sigma=sigma)
        torch.testing.assert_close(sgbm(pair)[0, 0], direct_opencv_wls(left, right, 16, lam, sigma),
                                   equal_nan=True, rtol=0, atol=0)
    plain = SGBMStereo(num_disparities=16)(pair)
    filtered = SGBMStereo(num_disparities=16, wls=True)(pair)
    # holes are left only in the first columns, whose matches fall outside the right view (shifted by 7 px): there
    # OpenCV's filter writes its int16 saturation, which is a hole, not a disparity of 2047.9 px
    assert torch.isnan(plain).any() and torch.isnan(filtered[0, 0, :, :8]).any()
    assert not torch.isnan(filtered[0, 0, :, 8:]).any() and not (filtered > 16).any()
    assert ((filtered[0, 0, 3:-3, 10:-3] - 7).abs() <= 1).float().mean() > 0.9


def test_wls_matches_opencv_for_every_pair_of_a_batch():
    # OpenCV's WLS filter switches its matcher's checks off when it is made: on a real scene (where the checks
    # matter) every pair of a batch must be matched as OpenCV's own usage does, whatever its place in the batch
    from skimage.data import stereo_motorcycle

    left, right, _ = stereo_motorcycle()
    views = [np.ascontiguousarray(v[::2, ::2]) for v in (left, right)]
    pair = torch.from_numpy(np.stack(views)).permute(0, 3, 1, 2)[None].float().div(255)
    batch = torch.cat([pair, pair.flip(1), pair])  # the pair, another pair, the pair again
    sgbm = SGBMStereo(num_disparities=48, pad_border=False, wls=True)
    out = sgbm(batch)
    grey = sgbm._to_uint8(pair)[0]
    expected = direct_opencv_wls(grey[0], grey[1], 48, 8000.0, 1.5)
    for item in (0, 2):
        torch.testing.assert_close(out[item, 0], expected, equal_nan=True, rtol=0, atol=0)
    unchecked = SGBMStereo(num_disparities=48, pad_border=False)(pair)
    assert (out[0].isnan() != unchecked[0].isnan()).any()  # the filter's result differs from plain SGBM's


def test_wls_saturation_is_a_hole_not_a_disparity():
    # on the sample OpenCV's filter writes its int16 maximum (2047.9 px) at a few pixels of the brightest exposure
    from mestereo.data import sample_motorcycle

    stack = sample_motorcycle()["stereo"]
    out = SGBMStereo(wls=True)(stack)
    assert torch.isfinite(out).any() and not (out > 96).any()


def test_wls_right_view_and_config():
    texture = torch.rand(1, 3, 40, 100)
    pair = torch.stack([texture[..., :80], texture[..., 6:86]], dim=1)
    sgbm = instantiate(compose(["backend=sgbm", "backend.wls=true", "backend.num_disparities=16"]).backend)
    assert sgbm.wls and sgbm.wls_lambda == 8000.0 and sgbm.wls_sigma == 1.5
    out = sgbm.match(pair)
    torch.testing.assert_close(out["disparity"], sgbm(pair), equal_nan=True)
    right = out["disparity_right"][0, 0]
    assert near_shift(right[3:-3, 3:-20]) > 0.9


def test_wls_without_ximgproc_says_which_opencv_to_install(monkeypatch):
    import cv2

    monkeypatch.delattr(cv2, "ximgproc", raising=False)
    with pytest.raises(ImportError, match="opencv-contrib-python-headless"):
        SGBMStereo(wls=True)
    SGBMStereo()  # the plain matcher does not need it
    for kwargs in ({"wls_lambda": 0.0}, {"wls_sigma": -1.0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            SGBMStereo(**kwargs)


def occluding_square(near=14, far=4, h=48, w=96, top=12, size=24, left=40):
    """A textured square at disparity ``near`` in front of a textured wall at ``far``: left pixel x of the wall
    matches right pixel x - far, of the square x - near. The wall's pixels just left of the square are seen by the
    left camera only (an occlusion ``near - far`` px wide), and those just right of it by the right one only."""
    wall, square = torch.rand(3, h, w + far), torch.rand(3, size, size)
    left_view, right_view = wall[..., :w].clone(), wall[..., far:far + w].clone()
    left_view[:, top:top + size, left:left + size] = square
    right_view[:, top:top + size, left - near:left - near + size] = square
    return torch.stack([left_view, right_view])[None]


def test_occlusion_fill_gives_the_rows_background():
    pair, near, far = occluding_square(), 14, 4
    plain = SGBMStereo(num_disparities=16)(pair)[0, 0]
    filled = SGBMStereo(num_disparities=16, holes="background")(pair)[0, 0]
    rows = slice(14, 34)  # the square's rows, away from its top and bottom edges
    band = (rows, slice(40 - (near - far) + 2, 40 - 1))  # the wall the right camera cannot see
    hole = plain[band].isnan()
    assert hole.float().mean() > 0.5  # SGBM's left-right check leaves most of it a hole
    # they take the wall behind, not the square in front
    assert ((filled[band][hole] - far).abs() <= 1).float().mean() > 0.9
    matched = plain.isfinite()
    assert torch.equal(filled[matched], plain[matched])  # every match keeps its value
    assert filled[3:-3].isfinite().all()


def test_occlusion_fill_of_the_right_view_and_config():
    pair, near, far = occluding_square(), 14, 4
    sgbm = instantiate(compose(["backend=sgbm", "backend.holes=background", "backend.num_disparities=16"]).backend)
    assert (sgbm.holes, sgbm.holes_window, sgbm.holes_neighbours) == ("background", 31, 3)
    out = sgbm.match(pair)
    torch.testing.assert_close(out["disparity"], sgbm(pair))
    right = out["disparity_right"][0, 0]
    # in the right view the wall right of the square (right columns 10 + 24 ...) is seen by it alone
    plain = SGBMStereo(num_disparities=16).right_disparity(pair)[0, 0]
    band = (slice(14, 34), slice(40 - near + 24 + 1, 40 - far + 24 - 2))
    hole = plain[band].isnan()
    assert hole.float().mean() > 0.5
    assert ((right[band][hole] - far).abs() <= 1).float().mean() > 0.9
    assert right[3:-3, :-16].isfinite().all()


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"holes": "cap"}, ValueError, "holes must be None or 'background'"),
    ({"holes": "background", "holes_window": 4}, ValueError, "holes_window must be an odd number"),
    ({"holes_neighbours": 0}, ValueError, "holes_neighbours must be a number of hints >= 1"),
    ({"holes_window": 3.0}, TypeError, "holes_window"),
])
def test_occlusion_fill_options_are_checked(kwargs, error, match):
    with pytest.raises(error, match=match):
        SGBMStereo(**kwargs)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"block_size": "abc"}, "block_size must be an integer, got str 'abc'"),
    ({"num_disparities": 96.0}, "num_disparities must be an integer, got float 96.0"),
    ({"p1": True}, "p1 must be an integer, got bool True"),
    ({"wls_sigma": "x"}, "wls_sigma must be a number, got str 'x'"),
])
def test_settings_of_the_wrong_type_are_named(kwargs, match):
    with pytest.raises(TypeError, match=re.escape(match)):
        SGBMStereo(**kwargs)
