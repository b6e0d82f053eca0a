"""Procedural scenes: exact ground truth (warping reproduces the left view), occlusions, HDR, the data set."""

import pytest
import torch
import torch.nn.functional as F

from mestereo.data import ProceduralStereo, render_scene


def warp_right_by(scene, shift=0.0):
    """Left-view reconstruction from the right radiance at x - d (bilinear grid_sample) and the pixels to compare.

    Compared: known disparity, and both right pixels the sample interpolates show the left pixel's layer
    (so interpolation never mixes surfaces across a depth edge).
    """
    radiance, disparity, labels = scene["radiance"], scene["disparity"][0], scene["labels"][:, 0]
    height, width = disparity.shape
    y, x = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32),
                          indexing="ij")
    xs = x - torch.nan_to_num(disparity) - shift
    grid = torch.stack([xs / (width - 1) * 2 - 1, y / (height - 1) * 2 - 1], dim=-1)[None]
    warped = F.grid_sample(radiance[1:], grid, mode="bilinear", align_corners=True)[0]
    lo = xs.floor().clamp(0, width - 1).long()
    hi = (lo + 1).clamp(max=width - 1)
    same = (labels[1].gather(1, lo) == labels[0]) & (labels[1].gather(1, hi) == labels[0])
    return warped, ~disparity.isnan() & same & (xs >= 0)


def layer_normalised_error(scene, warped, mask):
    """Largest and mean |warped - left| on ``mask``, each pixel relative to the brightest radiance of its layer."""
    left, labels = scene["radiance"][0], scene["labels"][0, 0]
    error = (warped - left).abs().amax(0)
    worst, total = 0.0, []
    for k in labels[mask].unique():
        pixels = mask & (labels == k)
        relative = error[pixels] / left[:, pixels].amax()
        worst, total = max(worst, relative.max().item()), total + [relative]
    return worst, torch.cat(total).mean().item()


@pytest.mark.parametrize("seed, background_slant", [(s, 0.1) for s in range(6)] + [(s, 1.0) for s in range(3)])
def test_warping_the_right_view_reproduces_the_left(seed, background_slant):
    # magnified textures: bilinear interpolation is then nearly exact, so the tolerance is tight
    scene = render_scene(seed, 64, 96, texture_scale=(0.02, 0.04), background_slant=background_slant)
    warped, mask = warp_right_by(scene)
    assert mask.float().mean() > 0.6
    worst, mean = layer_normalised_error(scene, warped, mask)
    assert worst < 0.01 and mean < 2e-4


def test_default_textures_pin_the_disparity_to_a_fraction_of_a_pixel():
    errors, shifted = [], []
    for seed in range(4):
        scene = render_scene(100 + seed, 64, 96)
        warped, mask = warp_right_by(scene)
        errors.append(layer_normalised_error(scene, warped, mask)[1])
        for shift in (-0.5, 0.5):
            warped, mask_shifted = warp_right_by(scene, shift)
            shifted.append(layer_normalised_error(scene, warped, mask & mask_shifted)[1])
    assert max(errors) < 0.015
    assert min(shifted) > 3 * max(errors)  # half a pixel off is clearly worse: the ground truth is sharp


def test_occluded_pixels_are_nan_and_do_not_match():
    scene = render_scene(7, 64, 96, layers=(4, 5))
    disparity, surface = scene["disparity"][0], scene["surface_disparity"][0]
    occluded = disparity.isnan()
    assert 0.01 < occluded.float().mean() < 0.5
    assert torch.equal(disparity[~occluded], surface[~occluded])
    # at their own surface's disparity, occluded pixels inside the right image see another surface there
    x = torch.arange(disparity.shape[1]).expand_as(disparity)
    warped, _ = warp_right_by({**scene, "disparity": surface[None]})
    _, valid = warp_right_by(scene)
    hidden = occluded & (x - surface >= 0)
    assert hidden.sum() > 20
    error = (warped - scene["radiance"][0]).abs().amax(0) / scene["radiance"][0].amax(0).clamp_min(1e-6)
    assert error[hidden].median() > 10 * error[valid].median()


def test_disparity_range_and_slanted_planes():
    scene = render_scene(3, 64, 96, min_disparity=4.0, max_disparity=20.0)
    known = scene["disparity"][~scene["disparity"].isnan()]
    assert known.min() >= 4.0 - 1e-3 and known.max() <= 20.0 + 1e-3
    slanted = 0
    for seed in range(10):
        scene = render_scene(seed, 48, 64)
        d, labels = scene["disparity"][0], scene["labels"][0, 0]
        for k in labels.unique():
            values = d[(labels == k) & ~d.isnan()]
            slanted += int(values.numel() > 10 and values.max() - values.min() > 0.5)
    assert slanted >= 5  # fronto-parallel and slanted layers both occur


def test_background_slant_spreads_the_background_and_keeps_it_in_range():
    def background_spread(slant):
        spreads = []
        for seed in range(12):
            scene = render_scene(seed, 48, 64, min_disparity=2.0, max_disparity=40.0, background_slant=slant,
                                 layers=(0, 0))  # the background alone: its plane is the whole image
            d = scene["surface_disparity"][0]
            assert d.min() >= 2.0 - 1e-4
            assert d.max() <= 2.0 + max(0.2 + slant, 2 * slant) * 38 + 1e-3  # the documented upper bound
            spreads.append(float(d.max() - d.min()))
        return max(spreads)

    # 0.1 of the 38 px range along each axis at most; 1.0 lets a plane change by tens of pixels, like a floor
    assert background_spread(0.1) <= 0.2 * 38 + 1e-3
    assert background_spread(1.0) > 0.5 * 38


def test_radiance_is_hdr_and_no_exposure_holds_the_whole_scene():
    spans = []
    for index in range(6):
        luminance = render_scene(index, 48, 64, stops=8.0)["radiance"][0].mean(0).flatten()
        low, high = torch.quantile(luminance, torch.tensor([0.02, 0.98]))
        spans.append(torch.log2(high / low).item())
    assert min(spans) > 4 and sorted(spans)[len(spans) // 2] > 6  # stops between the 2% and 98% radiance
    dataset = ProceduralStereo(length=10, height=48, width=64, evs=(-2.0, 0.0, 2.0), stops=8.0)
    dark, bright = torch.zeros(len(dataset), 3), torch.zeros(len(dataset), 3)
    for index in range(len(dataset)):
        left = dataset[index]["stereo"][:, 0]
        dark[index] = (left.amax(1) <= 10 / 255).float().mean(dim=(1, 2))
        bright[index] = (left.amin(1) >= 250 / 255).float().mean(dim=(1, 2))
    loses = (dark > 0.005) | (bright > 0.005)
    assert (loses.float().mean(0) >= 0.8).all()  # each exposure loses shadows or highlights in most scenes
    assert (dark.mean(0).diff() < 0).all() and (bright.mean(0).diff() > 0).all()


def test_dataset_items_are_deterministic_and_of_the_standard_form():
    dataset = ProceduralStereo(length=3, height=32, width=48, evs=(-1.0, 1.0), seed=10)
    item = dataset[1]
    assert set(item) == {"stereo", "disparity", "calib", "name", "evs"} and item["name"] == "procedural-000011"
    assert item["evs"] == [-1.0, 1.0]
    assert item["stereo"].shape == (2, 2, 3, 32, 48) and item["disparity"].shape == (1, 32, 48)
    assert item["stereo"].min() >= 0 and item["stereo"].max() <= 1
    assert torch.equal(item["stereo"], dataset[1]["stereo"]) and not torch.equal(item["stereo"], dataset[2]["stereo"])
    assert torch.equal(dataset[-1]["stereo"], dataset[2]["stereo"])
    assert {"focal", "baseline", "doffs"} <= set(item["calib"])
    with pytest.raises(IndexError):
        dataset[3]
    assert ProceduralStereo(length=1, height=16, width=24, evs=None)[0]["stereo"].shape == (1, 2, 3, 16, 24)
    batch = torch.utils.data.default_collate([dataset[0], dataset[1]])
    assert batch["stereo"].shape == (2, 2, 2, 3, 32, 48) and batch["calib"]["focal"].shape == (2,)


def test_bad_options():
    with pytest.raises(ValueError, match="min_disparity < max_disparity"):
        render_scene(0, 16, 16, min_disparity=5.0, max_disparity=2.0)
    with pytest.raises(ValueError, match="layers"):
        render_scene(0, 16, 16, layers=(3, 1))
    with pytest.raises(ValueError, match="background_slant"):
        render_scene(0, 16, 16, background_slant=-0.5)
    with pytest.raises(ValueError, match="length"):
        ProceduralStereo(length=0)
