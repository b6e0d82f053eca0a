"""Multi-exposure augmentation: deterministic per (seed, epoch, index), geometry-preserving flips and crops."""

from __future__ import annotations

import pytest
import torch

from mestereo.training.augment import AugmentedStereo, AugmentSettings, augment_item, crop_item, sample_generator

SHIFT = 3


def shifted_item(n: int = 3, height: int = 12, width: int = 20) -> dict:
    """Left view L, right view R(x) = L(x + SHIFT): constant disparity SHIFT, in both views' ground truth."""
    torch.manual_seed(0)
    base = torch.rand(3, height, width + SHIFT)
    left, right = base[..., :width], base[..., SHIFT:]
    gains = torch.linspace(0.3, 1.0, n).view(n, 1, 1, 1, 1)  # darkest first
    stereo = (torch.stack([left, right])[None] * gains).clamp(0, 1)
    d = torch.full((1, height, width), float(SHIFT))
    d_left = torch.where(torch.arange(width) >= SHIFT, d, torch.nan)  # x - d < 0: no match in the right view
    d_right = torch.where(torch.arange(width) < width - SHIFT, d, torch.nan)  # x + d >= W: none in the left
    return {"stereo": stereo, "disparity": d_left, "disparity_right": d_right, "name": "shifted"}


def assert_views_match(stereo: torch.Tensor, disparity: torch.Tensor) -> None:
    """left(x) == right(x - d) on every pixel with ground truth (integer disparities here)."""
    _, _, _, h, w = stereo.shape
    ys, xs = torch.nonzero(torch.isfinite(disparity[0]), as_tuple=True)
    assert len(xs) > 0
    xr = xs - disparity[0, ys, xs].long()
    torch.testing.assert_close(stereo[:, 0, :, ys, xs], stereo[:, 1, :, ys, xr])


@pytest.mark.parametrize("hflip, vflip", [(1.0, 0.0), (0.0, 1.0), (1.0, 1.0)])
def test_flips_keep_the_stereo_geometry(hflip, vflip):
    item = shifted_item()
    settings = AugmentSettings(responses=(), hflip=hflip, vflip=vflip)
    out = augment_item(item, settings, sample_generator(0, 0, 0))
    assert_views_match(out["stereo"], out["disparity"])
    if hflip:  # the new left view is the mirrored old right view
        torch.testing.assert_close(out["stereo"][:, 0].flip(-1).flip(-2) if vflip else out["stereo"][:, 0].flip(-1),
                                   item["stereo"][:, 1])


def test_horizontal_flip_needs_the_right_views_ground_truth():
    item = shifted_item()
    del item["disparity_right"]
    out = augment_item(item, AugmentSettings(responses=(), hflip=1.0, vflip=0.0), sample_generator(0, 0, 0))
    torch.testing.assert_close(out["stereo"], item["stereo"])  # not flipped


def test_crop_drops_matches_outside_the_right_view():
    item = shifted_item()
    stereo, disparity = crop_item(item["stereo"], item["disparity"], 2, 5, 8, 10)
    assert stereo.shape[-2:] == (8, 10) and disparity.shape == (1, 8, 10)
    assert torch.isnan(disparity[..., :SHIFT]).all() and torch.isfinite(disparity[..., SHIFT:]).all()
    assert_views_match(stereo, disparity)


def test_same_key_same_sample_and_epochs_differ():
    from mestereo.data.procedural import ProceduralStereo

    ds = AugmentedStereo(ProceduralStereo(length=3, height=36, width=52, exposure={"evs": (-2.0, 0.0, 2.0)}),
                         {"crop": [32, 48], "exposures": 2}, seed=7)
    a, b, c = ds[(1, 4)], ds[(1, 4)], ds[(1, 5)]
    assert a["stereo"].shape == (2, 2, 3, 32, 48)
    torch.testing.assert_close(a["stereo"], b["stereo"])
    torch.testing.assert_close(a["disparity"], b["disparity"], equal_nan=True)
    assert not torch.equal(a["stereo"], c["stereo"])
    assert 0 <= float(a["stereo"].min()) and float(a["stereo"].max()) <= 1


def test_exposure_subsets_stay_darkest_first():
    item = shifted_item(n=5)
    for index in range(6):
        out = augment_item(item, AugmentSettings(exposures=3, responses=(), vflip=0.0, hflip=0.0),
                           sample_generator(0, 0, index))
        means = out["stereo"].mean(dim=(1, 2, 3, 4))
        assert out["stereo"].shape[0] == 3 and torch.all(means[1:] > means[:-1])


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="crop"):
        AugmentSettings.create({"crop": [0, 10]})
    with pytest.raises(ValueError, match="responses"):
        AugmentSettings.create({"responses": ["linear"]})
    with pytest.raises(ValueError, match="unknown augmentation options"):
        AugmentSettings.create({"rotate": 1})
    with pytest.raises(ValueError, match="larger than the images"):
        augment_item(shifted_item(), AugmentSettings(crop=(40, 40)), sample_generator(0, 0, 0))


# --- right view only: shift, blur, colour, eraser, noise

RIGHT_ONLY = ("right_vshift", "right_blur", "right_color", "right_eraser", "right_noise")


def right_only(key: str, **options) -> AugmentSettings:
    return AugmentSettings(responses=(), vflip=0.0, hflip=0.0, **{key: 1.0}, **options)


def smooth_item(height: int = 24, width: int = 32) -> dict:
    """Smooth mid-grey views (no clipping after a jitter), constant disparity SHIFT."""
    item = shifted_item(2, height, width)
    stereo = torch.nn.functional.avg_pool2d(item["stereo"].flatten(0, 1), 3, stride=1, padding=1)
    return {**item, "stereo": 0.25 + 0.5 * stereo.view_as(item["stereo"])}


@pytest.mark.parametrize("key", RIGHT_ONLY)
def test_right_view_augmentations_change_only_the_right_view_and_follow_the_generator(key):
    item = smooth_item()
    out = augment_item(item, right_only(key), sample_generator(0, 0, 0))
    assert torch.equal(out["stereo"][:, 0], item["stereo"][:, 0].clamp(0, 1))
    assert not torch.equal(out["stereo"][:, 1], item["stereo"][:, 1])
    assert torch.equal(out["disparity"].nan_to_num(-1.0), item["disparity"].nan_to_num(-1.0))
    again = augment_item(item, right_only(key), sample_generator(0, 0, 0))
    other = augment_item(item, right_only(key), sample_generator(0, 0, 1))
    assert torch.equal(out["stereo"], again["stereo"]) and not torch.equal(out["stereo"], other["stereo"])


def test_new_keys_off_reproduce_the_plain_augmentation():
    off = {key: 0.0 for key in RIGHT_ONLY}
    item = shifted_item(3, 16, 24)
    for index in range(4):
        plain = augment_item(item, AugmentSettings(crop=(12, 20), exposures=2), sample_generator(0, 0, index))
        explicit = augment_item(item, AugmentSettings(crop=(12, 20), exposures=2, keep_border=False, **off),
                                sample_generator(0, 0, index))
        assert torch.equal(plain["stereo"], explicit["stereo"])
        assert torch.equal(plain["disparity"].nan_to_num(-1.0), explicit["disparity"].nan_to_num(-1.0))
    # a right-only feature draws after the rest: the left views are those of the plain augmentation
    noisy = augment_item(item, AugmentSettings(crop=(12, 20), exposures=2, right_noise=1.0, right_eraser=1.0),
                         sample_generator(0, 0, 3))
    assert torch.equal(noisy["stereo"][:, 0], plain["stereo"][:, 0])


def test_vertical_jitter_is_a_sub_pixel_shift_of_the_rows():
    item = smooth_item()
    right = item["stereo"][:, 1]
    out = augment_item(item, right_only("right_vshift"), sample_generator(0, 0, 2))["stereo"][:, 1]
    # a bilinear shift by t in (-1, 1): out(y) = (1 - |t|) in(y) + |t| in(y -+ 1) on the inner rows
    inner = out[..., 1:-1, :] - right[..., 1:-1, :]
    fits = []
    for neighbour in (right[..., :-2, :], right[..., 2:, :]):
        step = neighbour - right[..., 1:-1, :]
        t = (inner * step).sum() / (step * step).sum()
        fits.append(((inner - t * step).abs().max().item(), t.item()))
    residual, t = min(fits)
    assert residual < 1e-5 and 0.0 < t <= 1.0


def test_colour_jitter_is_an_affine_map_per_channel():
    item = smooth_item()
    right = item["stereo"][:, 1]
    out = augment_item(item, right_only("right_color"), sample_generator(0, 0, 0))["stereo"][:, 1]
    for k in range(right.shape[0]):
        for c in range(3):
            x, y = right[k, c].flatten().double(), out[k, c].flatten().double()
            design = torch.stack([x, torch.ones_like(x)], dim=1)
            slope, offset = torch.linalg.lstsq(design, y[:, None]).solution[:, 0]
            assert (design @ torch.stack([slope, offset]) - y).abs().max() < 1e-5
            assert 0.8 * 0.8 - 1e-6 <= slope <= 1.2 * 1.2 + 1e-6  # gain times contrast


def test_eraser_fills_one_box_with_the_mean_colour():
    item = smooth_item(40, 60)
    right = item["stereo"][:, 1]
    out = augment_item(item, right_only("right_eraser"), sample_generator(0, 0, 0))["stereo"][:, 1]
    changed = (out != right).any(dim=(0, 1))
    rows, cols = changed.any(1).nonzero()[:, 0], changed.any(0).nonzero()[:, 0]
    height, width = rows.max() - rows.min() + 1, cols.max() - cols.min() + 1
    assert changed.sum() >= 0.95 * height * width  # one box (a few of its pixels may equal the mean)
    assert 0.15 * 40 - 1 <= height <= 0.3 * 40 + 1 and 0.15 * 60 - 1 <= width <= 0.3 * 60 + 1
    box = out[..., rows.min() : rows.max() + 1, cols.min() : cols.max() + 1]
    torch.testing.assert_close(box, right.mean(dim=(2, 3), keepdim=True).expand_as(box))


def test_right_noise_and_blur_have_their_strength():
    item = smooth_item(64, 96)
    right = item["stereo"][:, 1]
    noisy = augment_item(item, right_only("right_noise", right_noise_sigma=0.02), sample_generator(0, 0, 0))
    assert abs((noisy["stereo"][:, 1] - right).std().item() - 0.02) < 0.002
    # the blur against OpenCV's at a pinned sigma (7 taps, the border replicated)
    import cv2

    out = augment_item(item, right_only("right_blur", right_blur_sigma=(0.9, 0.9)), sample_generator(0, 0, 0))
    for k in range(right.shape[0]):
        image = right[k].permute(1, 2, 0).numpy()
        reference = cv2.GaussianBlur(image, (7, 7), 0.9, borderType=cv2.BORDER_REPLICATE)
        torch.testing.assert_close(out["stereo"][k, 1], torch.from_numpy(reference).permute(2, 0, 1), atol=1e-5, rtol=0)


def test_keep_border_keeps_the_matches_left_of_the_crop():
    item = shifted_item()
    _, dropped = crop_item(item["stereo"], item["disparity"], 2, 5, 8, 10)
    _, kept = crop_item(item["stereo"], item["disparity"], 2, 5, 8, 10, keep_border=True)
    assert dropped[..., :SHIFT].isnan().all() and kept.isfinite().all()
    _, edge = crop_item(item["stereo"], item["disparity"], 2, 0, 8, 10, keep_border=True)
    assert edge[..., :SHIFT].isnan().all()  # the item's own unknowns stay unknown


def test_wide_procedural_crops_lose_no_match_to_the_crop_border():
    import math

    from mestereo.data.procedural import ProceduralStereo

    data = ProceduralStereo(length=3, height=40, width=64, exposure={"evs": (0.0,)}, margin=math.inf,
                            max_disparity=24.0)
    settings = {"crop": [32, 40], "responses": [], "vflip": 0.0, "keep_border": True}
    for index in range(3):
        full = data[index]["disparity"]
        crop = AugmentedStereo(data, settings, seed=index)[index]["disparity"]
        top, left = next((t, c) for t in range(9) for c in range(25)
                         if torch.equal(full[:, t : t + 32, c : c + 40].nan_to_num(-1), crop.nan_to_num(-1)))
        assert top >= 0 and left >= 0  # the crop's unknowns are exactly the scene's occlusions


def test_bad_right_view_settings_are_named():
    with pytest.raises(ValueError, match="right_noise"):
        AugmentSettings.create({"right_noise": 1.5})
    with pytest.raises(ValueError, match="right_gain"):
        AugmentSettings.create({"right_gain": [1.2, 0.8]})
    with pytest.raises(ValueError, match="right_noise_sigma"):
        AugmentSettings.create({"right_noise_sigma": -0.1})
    with pytest.raises(ValueError, match="right_blur_sigma"):
        AugmentSettings.create({"right_blur_sigma": [0.0, 1.0]})
    with pytest.raises(ValueError, match="right_eraser_size"):
        AugmentSettings.create({"right_eraser_size": [0.5, 1.5]})
    assert AugmentSettings.create({"right_gain": [0.9, 1.1]}).right_gain == (0.9, 1.1)
