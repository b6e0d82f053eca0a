import math

import pytest
import torch

from mestereo import DisparityFusion
from mestereo.data.exposure import noise_std
from mestereo.fusion.confidence import (
    QUANTISATION_STD,
    LeftRightConsistency,
    SignalToNoise,
    ValidDensity,
    expected_noise_std,
    lr_consistency,
    signal_to_noise,
    valid_density,
)
from mestereo.pipeline import StereoFusionPipeline

NAN = float("nan")


def test_lr_consistency_by_hand():
    # a fronto-parallel plane at 2 px: consistent everywhere its match lies in the right view
    dl = torch.full((1, 1, 2, 8), 2.0)
    dr = torch.full((1, 1, 2, 8), 2.0)
    c = lr_consistency(dl, dr)
    assert c[..., :2].eq(0).all() and c[..., 2:].eq(1).all()
    # right view says 3 px: error 1 px -> exp(-1/2)
    c = lr_consistency(dl, torch.full_like(dr, 3.0), tau=1.0)
    assert c[0, 0, 0, 5].item() == pytest.approx(math.exp(-0.5), rel=1e-6)
    # fractional disparity samples the right map linearly: d_R = x at x - 1.5 -> err = |1.5 - (x - 1.5)|
    ramp = torch.arange(8.0).view(1, 1, 1, 8)
    c = lr_consistency(torch.full((1, 1, 1, 8), 1.5), ramp, tau=2.0)
    x = 5
    err = 1.5 - (x - 1.5)
    assert c[0, 0, 0, x].item() == pytest.approx(math.exp(-(err**2) / 8), rel=1e-5)


def test_lr_consistency_zero_on_holes_either_side():
    dl = torch.full((1, 3, 1, 4, 10), 2.0)
    dr = torch.full((1, 3, 1, 4, 10), 2.0)
    dl[0, 0, 0, 1, 5] = NAN
    dr[0, 1, 0, 2, 4] = NAN  # the match of left pixel (2, 6)
    c = lr_consistency(dl, dr)
    assert c[0, 0, 0, 1, 5] == 0 and c[0, 1, 0, 2, 6] == 0 and c[0, 2, 0, 2, 6] == 1


def test_snr_noise_model_matches_the_simulation_noise_in_linear_light():
    g = torch.linspace(0.01, 0.9, 7).view(1, 1, 1, 7)
    ours = expected_noise_std(g, response="gamma", gamma=1.0)
    gain = (0.299**2 + 0.587**2 + 0.114**2) ** 0.5
    ref = ((noise_std(g) * gain) ** 2 + QUANTISATION_STD**2).sqrt()
    torch.testing.assert_close(ours, ref, rtol=1e-5, atol=1e-7)


def test_snr_is_zero_on_flat_and_clipped_and_high_on_lit_texture():
    assert signal_to_noise(torch.full((1, 3, 12, 12), 0.4)).max() == 0
    assert signal_to_noise(torch.ones(1, 3, 12, 12)).max() == 0
    checker = (torch.arange(12).view(-1, 1) + torch.arange(12)).remainder(2).float()
    lit = (0.3 + 0.4 * checker).expand(1, 3, 12, 12)
    dark = (0.01 + 0.008 * checker).expand(1, 3, 12, 12)
    assert signal_to_noise(lit).min() > 0.99
    assert signal_to_noise(dark).mean() < signal_to_noise(lit).mean() - 0.3


def test_valid_density_by_hand():
    d = torch.ones(1, 1, 3, 3)
    d[0, 0, 1, 1] = NAN
    v = valid_density(d, 3)
    assert v[0, 0, 1, 1] == 0 and v[0, 0, 0, 0].item() == pytest.approx(8 / 9)


def test_gradcheck_confidence_measures():
    dl = (2 + torch.rand(1, 2, 1, 4, 9, dtype=torch.float64)).requires_grad_()
    dr = (2 + torch.rand(1, 2, 1, 4, 9, dtype=torch.float64)).requires_grad_()
    tau = torch.tensor(1.3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lr_consistency, (dl, dr, tau))
    img = (0.2 + 0.6 * torch.rand(1, 2, 3, 7, 7, dtype=torch.float64)).requires_grad_()
    assert torch.autograd.gradcheck(lambda x: signal_to_noise(x, 3), (img,))


@pytest.mark.parametrize("value", [0.0, 1.0, 0.5])
def test_gradients_finite_on_flat_and_saturated_input(value):
    img = torch.full((1, 2, 3, 8, 8), value, requires_grad=True)
    d = torch.full((1, 2, 1, 8, 8), 3.0, requires_grad=True)
    (signal_to_noise(img).sum() + lr_consistency(d, d).sum()).backward()
    assert img.grad.isfinite().all() and d.grad.isfinite().all()


def test_modules_match_functionals():
    d, r = 2 + torch.rand(1, 2, 1, 5, 9), 2 + torch.rand(1, 2, 1, 5, 9)
    torch.testing.assert_close(LeftRightConsistency(0.7)(d, r), lr_consistency(d, r, 0.7))
    img = torch.rand(1, 2, 3, 9, 9)
    torch.testing.assert_close(SignalToNoise(5)(img), signal_to_noise(img, 5))
    torch.testing.assert_close(ValidDensity(5)(d), valid_density(d, 5))


def test_consistency_weight_prefers_the_consistent_exposure():
    h, w = 6, 20
    good = torch.full((1, 1, 1, h, w), 4.0)
    bad = torch.full((1, 1, 1, h, w), 9.0)
    disparities = torch.cat([good, bad], 1)
    right = torch.cat([good, torch.full_like(bad, 5.0)], 1)  # the second exposure disagrees by 4 px
    images = torch.full((1, 2, 3, h, w), 0.5)
    f = DisparityFusion(contrast=0.0, exposure=0.0, consistency=1.0, levels=1)
    out = f(disparities, images, right)
    e = math.exp(-(4.0**2) / 2)  # consistency of the second exposure
    torch.testing.assert_close(out[..., 10:], torch.full_like(out[..., 10:], (4.0 + 9.0 * e) / (1.0 + e)))
    with pytest.raises(ValueError, match="disparities_right is needed"):
        f(disparities, images)


def test_fill_option_fills_pixels_no_exposure_has():
    d = 5 + torch.rand(1, 2, 1, 12, 12)
    d[..., 4:6, 4:6] = NAN
    images = torch.rand(1, 2, 3, 12, 12)
    assert DisparityFusion()(d, images).isnan().sum() == 4
    filled = DisparityFusion(fill=True)(d, images)
    assert filled.isfinite().all() and (filled[..., 4:6, 4:6] > 5).all() and (filled[..., 4:6, 4:6] < 6).all()


class _Shift(torch.nn.Module):
    """A stand-in matcher: a pair whose right view is the left shifted by k px has disparity k."""

    def forward(self, pair):
        left, right = pair[:, 0, 0], pair[:, 1, 0]
        errs = torch.stack([(left[..., k:] - right[..., : right.shape[-1] - k]).abs().mean((-1, -2)) for k in range(6)])
        k = errs.argmin(0).to(pair.dtype)
        return k.view(-1, 1, 1, 1).expand(-1, 1, *pair.shape[-2:]).clone()


def test_pipeline_gives_right_view_disparities_through_the_mirrored_pair():
    torch.manual_seed(0)
    scene = torch.rand(1, 3, 10, 40)
    left, right = scene[..., 0:30], scene[..., 3:33]  # a scene point at x in the left view is at x - 3 in the right
    stack = torch.stack([left, right], 1)[:, None].expand(1, 2, 2, 3, 10, 30)
    pipe = StereoFusionPipeline(_Shift(), DisparityFusion(consistency=1.0))
    out = pipe(stack, return_intermediates=True)
    assert out["disparities"].eq(3).all() and out["disparities_right"].eq(3).all()
    assert (out["disparity"][..., 3:] - 3).abs().max() < 1e-4


# --- the fast forms against the plain formulas they replace -------------------------------------------

from kornia.filters import box_blur  # noqa: E402

from mestereo.fusion.measures import grey  # noqa: E402


def _snr_reference(images, window, response="srgb"):
    # box means as dense convolutions, the noise model on the maps as they are
    g = grey(images).reshape(-1, 1, *images.shape[-2:])
    mean = box_blur(g, window, border_type="reflect")
    var = (box_blur(g * g, window, border_type="reflect") - mean * mean).clamp_min(0)
    noise2 = expected_noise_std(mean, response=response) ** 2
    conf = (var - noise2).clamp_min(0) / (var + 1e-12)
    return conf.reshape(*images.shape[:-3], 1, *images.shape[-2:])


def _lr_reference(dl, dr, tau):
    left, right = dl.reshape(-1, 1, *dl.shape[-2:]), dr.reshape(-1, 1, *dr.shape[-2:])
    width = left.shape[-1]

    def sample(values, x):
        inside = (x >= 0) & (x <= width - 1)
        xc = x.clamp(0, width - 1)
        lo = xc.floor().long().clamp(max=max(width - 2, 0))
        hi = (lo + 1).clamp(max=width - 1)
        t = xc - lo.to(x.dtype)
        return torch.gather(values, -1, lo) * (1 - t) + torch.gather(values, -1, hi) * t, inside

    valid_l, valid_r = left.isfinite(), right.isfinite()
    left0 = torch.where(valid_l, left, torch.zeros_like(left))
    right0 = torch.where(valid_r, right, torch.zeros_like(right))
    target = torch.arange(width, dtype=left.dtype) - left0
    sampled, inside = sample(right0, target)
    right_ok, _ = sample(valid_r.to(left.dtype), target)
    conf = torch.exp(-((left0 - sampled) ** 2) / (2 * tau * tau))
    ok = valid_l & inside & (right_ok > 0.999)
    return torch.where(ok, conf, torch.zeros_like(conf)).reshape(dl.shape)


@pytest.mark.parametrize("response", ["srgb", "gamma"])
@pytest.mark.parametrize("size", [(23, 31), (8, 9), (5, 4)])
def test_snr_equals_the_convolution_formula(response, size):
    g = torch.Generator().manual_seed(size[0])
    # a textured, partly dark and partly clipped stack (the cases where var and the noise are close)
    base = torch.rand(1, 1, 3, *size, generator=g) * torch.linspace(0.05, 1.4, size[1])
    images = (base * torch.tensor([0.25, 1.0, 4.0]).view(1, 3, 1, 1, 1)).clamp(0, 1)
    images = (images * 255).round() / 255
    window = 7 if min(size) > 6 else 3
    torch.testing.assert_close(
        signal_to_noise(images, window, response=response), _snr_reference(images, window, response), rtol=0, atol=2e-5
    )


@pytest.mark.parametrize("holes", [False, True])
def test_lr_consistency_equals_the_plain_formula(holes):
    g = torch.Generator().manual_seed(int(holes))
    dl = 3 + 4 * torch.rand(2, 3, 1, 9, 16, generator=g)
    dr = dl + torch.randn(dl.shape, generator=g)
    if holes:
        dl[torch.rand(dl.shape, generator=g) < 0.2] = NAN
        dr[torch.rand(dr.shape, generator=g) < 0.2] = NAN
    assert torch.equal(lr_consistency(dl, dr, 1.5), _lr_reference(dl, dr, 1.5))


def test_valid_density_equals_the_convolution_formula():
    d = torch.ones(2, 3, 1, 11, 13)
    d[torch.rand(d.shape, generator=torch.Generator().manual_seed(5)) < 0.3] = NAN
    valid = d.reshape(-1, 1, 11, 13).isfinite()
    ref = torch.where(valid, box_blur(valid.float(), 7, border_type="replicate"), torch.zeros(valid.shape))
    torch.testing.assert_close(valid_density(d, 7), ref.reshape(d.shape), rtol=0, atol=2e-7)


def test_snr_window_larger_than_the_image_folds_the_border():
    # reflect-101 folds repeatedly where the box is wider than the image (as OpenCV's borders)
    out = signal_to_noise(torch.rand(1, 3, 3, 4), 7)
    assert out.shape == (1, 1, 3, 4) and out.isfinite().all()
