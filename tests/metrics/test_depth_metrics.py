"""depth_metrics against values worked out by hand, pixel by pixel, on tiny maps."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from skimage.metrics import structural_similarity

from mestereo.metrics import (
    DEPTH_KEYS,
    STEREO_KEYS,
    cap_to_farthest,
    depth_metrics,
    farthest_disparity,
    metrics_on_depth,
)

NAN = float("nan")


def as_map(values, dtype=torch.float64):
    return torch.tensor(values, dtype=dtype).view(1, 1, 1, -1)


# Five valid pixels with errors 1.5, 2.5, -3.5, 0, 4 and one pixel of unknown ground truth.
GT = [10.0, 20.0, 40.0, 80.0, 100.0, NAN]
PRED = [11.5, 22.5, 36.5, 80.0, 104.0, 5.0]
PAIRS = list(zip(PRED[:5], GT[:5], strict=True))


def test_smoke_keys_and_shapes():
    m = depth_metrics(as_map(PRED), as_map(GT))
    assert set(m) == set(DEPTH_KEYS) | set(STEREO_KEYS)
    assert all(v.shape == (1,) and v.dtype == torch.float64 for v in m.values())


def test_hand_values():
    m = depth_metrics(as_map(PRED), as_map(GT))
    n = len(PAIRS)
    expected = {
        "abs_rel": (1.5 / 10 + 2.5 / 20 + 3.5 / 40 + 0 / 80 + 4 / 100) / n,
        "sq_rel": (1.5**2 / 10 + 2.5**2 / 20 + 3.5**2 / 40 + 0 + 4**2 / 100) / n,
        "rmse": math.sqrt((1.5**2 + 2.5**2 + 3.5**2 + 0 + 4**2) / n),
        "log10": sum(abs(math.log10(p) - math.log10(g)) for p, g in PAIRS) / n,
        "rmse_log10": math.sqrt(sum((math.log10(p) - math.log10(g)) ** 2 for p, g in PAIRS) / n),
        "rmse_log": math.sqrt(sum((math.log(p) - math.log(g)) ** 2 for p, g in PAIRS) / n),
        # ratios 1.15, 1.125, 40/36.5 = 1.096, 1, 1.04: all below 1.25
        "delta1": 1.0, "delta2": 1.0, "delta3": 1.0,
        "epe": (1.5 + 2.5 + 3.5 + 0 + 4) / n,
        "bad1": 4 / n, "bad2": 3 / n, "bad3": 2 / n,
        # |e| > 3 px: 3.5 at gt 40 (8.75 % > 5 %) and 4 at gt 100 (4 %, not an outlier)
        "d1": 1 / n,
        "density": 1.0,
    }
    for key, value in expected.items():
        assert m[key].item() == pytest.approx(value, rel=1e-12), key


def test_delta_thresholds_by_hand():
    # ratios 1.2, 1.5, 1.9, 2.5 (both directions): below 1.25, 1.5625, 1.953125
    gt = as_map([10.0, 10.0, 19.0, 25.0])
    pred = as_map([12.0, 15.0, 10.0, 10.0])
    m = depth_metrics(pred, gt, space="depth")
    assert m["delta1"].item() == pytest.approx(1 / 4)
    assert m["delta2"].item() == pytest.approx(2 / 4)
    assert m["delta3"].item() == pytest.approx(3 / 4)


def test_holes_are_bad_and_left_out_of_errors():
    pred = as_map([11.5, NAN, 36.5, 80.0, 104.0, 5.0])  # the 2.5 px error is now a hole
    m = depth_metrics(pred, as_map(GT))
    assert m["epe"].item() == pytest.approx((1.5 + 3.5 + 0 + 4) / 4)
    assert m["abs_rel"].item() == pytest.approx((1.5 / 10 + 3.5 / 40 + 0 + 4 / 100) / 4)
    assert m["bad1"].item() == pytest.approx(4 / 5)  # 1.5, hole, 3.5, 4
    assert m["bad2"].item() == pytest.approx(3 / 5)  # hole, 3.5, 4
    assert m["bad3"].item() == pytest.approx(3 / 5)
    assert m["d1"].item() == pytest.approx(2 / 5)  # hole and the 3.5 px error
    assert m["density"].item() == pytest.approx(4 / 5)


def test_inf_prediction_is_a_hole():
    pred = as_map([11.5, float("inf"), 36.5, 80.0, 104.0, 5.0])
    m = depth_metrics(pred, as_map(GT))
    assert m["density"].item() == pytest.approx(4 / 5)
    assert m["bad2"].item() == pytest.approx(3 / 5)


def test_valid_mask_and_non_positive_gt_are_excluded():
    valid = torch.tensor([True, True, False, True, True, True]).view(1, 1, 1, -1)
    gt = as_map([10.0, 20.0, 40.0, 80.0, 100.0, 0.0])  # 0: unknown ground truth
    m = depth_metrics(as_map(PRED), gt, valid)
    assert m["epe"].item() == pytest.approx((1.5 + 2.5 + 0 + 4) / 4)
    assert m["bad3"].item() == pytest.approx(1 / 4)
    assert m["d1"].item() == pytest.approx(0.0)


def test_non_positive_prediction():
    m = depth_metrics(as_map([0.0, -2.0, 10.0]), as_map([5.0, 5.0, 10.0]))
    assert m["delta1"].item() == pytest.approx(1 / 3)  # only the exact pixel passes
    assert math.isinf(m["log10"].item()) and math.isinf(m["rmse_log"].item())
    assert m["epe"].item() == pytest.approx((5 + 7 + 0) / 3)


def test_min_and_max_value_clamp_and_filter():
    gt = as_map([1.0, 50.0, 90.0])
    pred = as_map([0.5, 70.0, 85.0])
    m = depth_metrics(pred, gt, space="depth", min_value=1.0, max_value=60.0)
    # gt 90 is out of range; pred 0.5 -> 1.0, pred 70 -> 60
    assert m["epe"].item() == pytest.approx((0.0 + 10.0) / 2)
    assert m["abs_rel"].item() == pytest.approx((0.0 + 10.0 / 50.0) / 2)


def test_depth_space_has_no_pixel_thresholds():
    md = depth_metrics(as_map(PRED), as_map(GT), space="depth")
    assert set(md) == set(DEPTH_KEYS)
    m = depth_metrics(as_map(PRED), as_map(GT))
    for key in DEPTH_KEYS:
        torch.testing.assert_close(md[key], m[key])


def test_batched_equals_per_sample():
    gt = torch.rand(3, 1, 16, 20) * 50 + 1
    pred = gt + torch.randn_like(gt) * 3
    pred[1, 0, :4] = NAN
    gt[2, 0, :, :5] = NAN
    m = depth_metrics(pred, gt)
    for b in range(3):
        single = depth_metrics(pred[b : b + 1], gt[b : b + 1])
        for key in m:
            torch.testing.assert_close(m[key][b : b + 1], single[key], equal_nan=True)


def test_empty_samples():
    gt = as_map([NAN, NAN]).repeat(2, 1, 1, 1)
    gt[1] = 4.0
    pred = as_map([NAN, NAN]).repeat(2, 1, 1, 1)
    m = depth_metrics(pred, gt)
    assert all(torch.isnan(v[0]) for v in m.values())  # no valid pixel
    assert m["density"][1] == 0 and m["bad2"][1] == 1 and m["d1"][1] == 1  # only holes
    assert torch.isnan(m["epe"][1]) and torch.isnan(m["ssim"][1])


def test_kornia_pooled_values_on_one_sample():
    import kornia.metrics as km

    gt = torch.rand(1, 1, 12, 14) * 40 + 5
    pred = gt + torch.randn_like(gt) * 4
    m = depth_metrics(pred, gt)
    assert m["bad2"].item() == pytest.approx(km.mean_bad_pixel_error(pred, gt, 2.0).item(), rel=1e-6)
    assert m["d1"].item() == pytest.approx(km.kitti_d1_error(pred, gt).item(), rel=1e-6)
    assert m["rmse"].item() == pytest.approx(km.root_mean_squared_disparity_error(pred, gt).item(), rel=1e-5)


def test_ssim_of_flat_maps_by_hand():
    # Flat ground truth: range 1 by convention, so g_n = 0 and p_n = a; both variances are 0 and
    # SSIM = (2 * 0 * a + c1) c2 / ((0 + a^2 + c1) c2) = c1 / (a^2 + c1), with c1 = 0.01^2.
    gt = torch.full((1, 1, 5, 6), 3.0, dtype=torch.float64)
    m = depth_metrics(gt + 0.1, gt)
    assert m["ssim"].item() == pytest.approx(1e-4 / (0.1**2 + 1e-4), rel=1e-6)
    assert depth_metrics(gt.clone(), gt)["ssim"].item() == pytest.approx(1.0, abs=1e-12)


def test_ssim_against_scikit_image():
    # A constant 6 px band around both maps makes any border padding agree, so scikit-image's
    # Gaussian SSIM (sigma 1.5, 11 taps, population covariance) is an independent reference.
    rng = np.random.default_rng(0)
    gt = np.full((32, 36), 0.5)
    gt[6:-6, 6:-6] = rng.random((20, 24))
    gt[6, 6], gt[7, 7] = 0.0, 1.0
    pred = gt.copy()
    pred[6:-6, 6:-6] = np.clip(gt[6:-6, 6:-6] + rng.normal(0, 0.1, (20, 24)), 0, 1)
    ref = structural_similarity(pred, gt, data_range=1.0, gaussian_weights=True, sigma=1.5,
                                use_sample_covariance=False, full=True)[1].mean()
    # Shifted to [1, 2] (gt > 0 is valid); the normalisation by the gt range maps it back to [0, 1].
    ours = depth_metrics(torch.from_numpy(pred + 1)[None, None], torch.from_numpy(gt + 1)[None, None])["ssim"]
    assert ours.item() == pytest.approx(ref, abs=1e-9)


def test_ssim_ignores_values_outside_the_mask():
    gt = torch.rand(1, 1, 12, 12, dtype=torch.float64) + 0.5
    pred = gt + 0.05 * torch.randn_like(gt)
    gt[..., :3, :] = NAN
    first = depth_metrics(pred, gt)["ssim"]
    pred2 = pred.clone()
    pred2[..., :3, :] = 1e6  # junk under invalid ground truth
    assert depth_metrics(pred2, gt)["ssim"].item() == pytest.approx(first.item(), rel=1e-12)
    assert 0.0 < first.item() < 1.0


def test_metrics_on_depth_by_hand():
    calib = {"baseline": 193.001, "focal": 994.978, "doffs": 31.086}
    gt = as_map([40.0, 20.0, NAN])
    pred = as_map([41.0, NAN, 3.0])

    def depth(d):
        return 193.001 * 994.978 / (d + 31.086)

    m = metrics_on_depth(pred, gt, calib)
    assert set(m) == set(DEPTH_KEYS)
    assert m["abs_rel"].item() == pytest.approx(abs(depth(41.0) - depth(40.0)) / depth(40.0))
    assert m["rmse"].item() == pytest.approx(abs(depth(41.0) - depth(40.0)))
    assert m["density"].item() == pytest.approx(1 / 2)


@pytest.mark.parametrize("cap_far", [False, True])
def test_metrics_on_depth_non_finite_prediction_is_a_hole(cap_far):
    # +inf disparity would be depth 0 (counted, infinite log error); like NaN it must be a hole, as in depth_metrics
    calib = {"baseline": 2.0, "focal": 20.0}  # depth = 40 / d
    gt = as_map([10.0, 4.0, 8.0, 5.0])  # depths 4, 10, 5, 8; the farthest (10) leaves pixel 3 uncapped
    pred = as_map([10.0, float("inf"), -float("inf"), 4.0])  # depths 4, hole, hole, 10
    m = metrics_on_depth(pred, gt, calib, cap_far=cap_far)
    assert m["density"].item() == pytest.approx(2 / 4)
    assert m["abs_rel"].item() == pytest.approx((0 + 2 / 8) / 2)
    assert m["rmse"].item() == pytest.approx(math.sqrt(4 / 2))
    assert m["log10"].item() == pytest.approx(math.log10(10 / 8) / 2)
    assert m["rmse_log"].item() == pytest.approx(math.sqrt(math.log(10 / 8) ** 2 / 2))


def test_far_cap_keeps_a_near_zero_disparity_from_deciding_the_depth_metrics():
    # doffs 0: a disparity of 1e-30 px is a depth of 4e31; without the cap abs_rel over three pixels is ~1e30
    calib = {"baseline": 2.0, "focal": 20.0}  # depth = 40 / d
    gt = as_map([10.0, 4.0, 8.0])  # depths 4, 10, 5: the farthest is 10
    pred = as_map([10.0, 1e-30, -3.0])  # right; "infinitely far"; beyond infinity
    plain = metrics_on_depth(pred, gt, calib)
    assert plain["abs_rel"].item() > 1e29 and plain["density"].item() == pytest.approx(2 / 3)
    capped = metrics_on_depth(pred, gt, calib, cap_far=True)
    # both far predictions count as 10: right for the second pixel, twice as far for the third
    assert capped["abs_rel"].item() == pytest.approx((0 + 0 + (10 - 5) / 5) / 3)
    assert capped["rmse"].item() == pytest.approx(math.sqrt(25 / 3))
    assert capped["density"].item() == 1.0


def test_far_cap_is_per_sample_and_keeps_holes_and_unknown_samples():
    gt = torch.tensor([4.0, 9.0, 6.0, 8.0]).reshape(2, 1, 1, 2)
    pred = torch.tensor([1.0, NAN, 2.0, 12.0]).reshape(2, 1, 1, 2)
    assert cap_to_farthest(pred, gt).flatten().tolist()[::2] == [4.0, 6.0]
    assert math.isnan(cap_to_farthest(pred, gt)[0, 0, 0, 1]) and cap_to_farthest(pred, gt)[1, 0, 0, 1] == 12.0
    unknown = torch.full_like(gt, NAN)
    assert torch.equal(cap_to_farthest(pred, unknown).nan_to_num(-1), pred.nan_to_num(-1))
    # ground truth at or beyond infinity (d + doffs <= 0) and pixels outside valid do not set the limit
    valid = torch.tensor([True, True, False, True]).reshape(2, 1, 1, 2)
    assert cap_to_farthest(pred, gt, doffs=-5.0, valid=valid).flatten().tolist()[::2] == [9.0, 8.0]
    with pytest.raises(TypeError, match="valid must be a bool tensor"):
        cap_to_farthest(pred, gt, valid=valid.float())
    with pytest.raises(ValueError, match="same shape"):
        cap_to_farthest(pred, gt[..., :1])

def test_exceptions():
    with pytest.raises(ValueError, match="pred must have shape"):
        depth_metrics(torch.rand(4, 4), torch.rand(4, 4))
    with pytest.raises(ValueError, match="same shape"):
        depth_metrics(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 5))
    with pytest.raises(TypeError, match="gt must be a floating-point"):
        depth_metrics(torch.rand(1, 1, 4, 4), torch.ones(1, 1, 4, 4, dtype=torch.int64))
    with pytest.raises(TypeError, match="valid must be a bool"):
        depth_metrics(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 4), torch.ones(1, 1, 4, 4))
    with pytest.raises(ValueError, match="valid must have the shape"):
        mask = torch.ones(1, 1, 4, 3, dtype=torch.bool)
        depth_metrics(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 4), mask)
    with pytest.raises(ValueError, match="space must be one of"):
        depth_metrics(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 4), space="inverse_depth")
    with pytest.raises(ValueError, match="calib must hold 'focal'"):
        metrics_on_depth(torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 4), {"baseline": 1.0})


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), scale=st.floats(0.1, 10.0))
def test_laws_perfect_prediction_and_scale_invariance(seed, scale):
    g = torch.Generator().manual_seed(seed)
    gt = torch.rand(1, 1, 8, 9, generator=g, dtype=torch.float64) * 50 + 1
    pred = gt * (1 + 0.3 * torch.randn(gt.shape, generator=g, dtype=torch.float64)).clamp_min(0.2)
    perfect = depth_metrics(gt.clone(), gt)
    for key in ("abs_rel", "sq_rel", "log10", "rmse_log10", "rmse", "rmse_log", "epe", "bad1", "d1"):
        assert perfect[key].item() == 0.0, key
    for key in ("delta1", "delta3", "density"):
        assert perfect[key].item() == 1.0, key
    assert perfect["ssim"].item() == pytest.approx(1.0, abs=1e-12)
    # relative and log errors, thresholds on ratios and the range-normalised SSIM ignore the unit
    base = depth_metrics(pred, gt, space="depth")
    scaled = depth_metrics(pred * scale, gt * scale, space="depth")
    for key in ("abs_rel", "log10", "rmse_log10", "rmse_log", "delta1", "delta2", "delta3", "ssim"):
        assert scaled[key].item() == pytest.approx(base[key].item(), rel=1e-9, abs=1e-12), key
    assert scaled["rmse"].item() == pytest.approx(scale * base["rmse"].item(), rel=1e-9)


def test_farthest_disparity_per_sample_with_offsets_and_valid():
    gt = torch.tensor([[[[10.0, 4.0, math.nan]]], [[[-1.0, 6.0, 3.0]]]])
    assert farthest_disparity(gt).tolist() == [4.0, 3.0]  # -1 px is unknown ground truth
    assert farthest_disparity(gt, doffs=torch.tensor([0.0, 2.0])).tolist() == [4.0, -1.0]  # -1 + 2 > 0 counts
    valid = torch.tensor([[[[True, False, True]]], [[[False, False, False]]]])
    assert farthest_disparity(gt, valid=valid).tolist() == [10.0, math.inf]  # a sample with nothing known
    with pytest.raises(TypeError, match="valid must be a bool tensor"):
        farthest_disparity(gt, valid=valid.float())


def test_log_floor_changes_the_log_metrics_alone():
    gt = torch.tensor([[[[10.0, 4.0]]], [[[10.0, 5.0]]]])
    pred = torch.tensor([[[[10.0, 0.0]]], [[[8.0, 5.0]]]])
    plain = depth_metrics(pred, gt)
    floored = depth_metrics(pred, gt, log_floor=torch.tensor([4.0, 4.0]))
    assert math.isinf(plain["log10"][0]) and floored["log10"][0] == pytest.approx(0.0, abs=1e-7)
    assert floored["rmse_log"][1] == pytest.approx(math.sqrt(math.log(8 / 10) ** 2 / 2))  # 8 px is above the floor
    for key in (k for k in plain if k not in ("log10", "rmse_log10", "rmse_log")):
        torch.testing.assert_close(floored[key], plain[key], equal_nan=True)
