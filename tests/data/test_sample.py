"""The embedded Motorcycle sample: data, calibration, ground-truth conventions and simulated exposures."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from mestereo.data import ExposureSettings, MotorcycleSample, motorcycle_calib, sample_motorcycle, stereo_illumination
from mestereo.data.exposure import simulate_stereo_exposures
from mestereo.data.sample import MOTORCYCLE_EXPOSURE, MOTORCYCLE_FULL_CALIB, motorcycle_pair
from mestereo.data.stack import BRACKET, exposure_settings


@pytest.fixture(scope="module")
def pair():
    return motorcycle_pair()


@pytest.fixture(scope="module")
def default_item():
    return sample_motorcycle()


def warp_right(right, disparity):
    """The right view sampled at x - d: the left view wherever the disparity is right."""
    height, width = disparity.shape[-2:]
    y, x = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32),
                          indexing="ij")
    xs = x - torch.nan_to_num(disparity[0])
    grid = torch.stack([xs / (width - 1) * 2 - 1, y / (height - 1) * 2 - 1], dim=-1)[None]
    return F.grid_sample(right[None], grid, mode="bilinear", align_corners=True)[0], xs >= 0


def photometric_error(left, right, disparity):
    warped, inside = warp_right(right, disparity)
    valid = ~disparity[0].isnan() & inside
    return (warped - left).abs().mean(0)[valid].mean().item()


def test_default_item_form(default_item):
    assert set(default_item) == {"stereo", "disparity", "calib", "name", "evs", "times"}
    assert default_item["evs"] == [-2.0, 0.0, 2.0]
    # exposure times 2^EV seconds: a quarter, one and four seconds
    assert default_item["times"].dtype == torch.float64 and default_item["times"].tolist() == [0.25, 1.0, 4.0]
    stereo = default_item["stereo"]
    assert stereo.shape == (3, 2, 3, 500, 741) and stereo.dtype == torch.float32
    assert stereo.min() >= 0 and stereo.max() <= 1
    assert default_item["disparity"].shape == (1, 500, 741) and default_item["name"] == "Motorcycle"
    means = stereo[:, 0].mean(dim=(1, 2, 3))
    assert (means.diff() > 0).all()  # darkest first


def test_unknown_disparity_is_nan(pair):
    from skimage import data

    _, _, shipped = data.stereo_motorcycle()
    _, disparity = pair
    assert torch.equal(disparity[0].isnan(), torch.from_numpy(~np.isfinite(shipped)))
    known = np.isfinite(shipped)
    np.testing.assert_array_equal(disparity[0].numpy()[known], shipped[known])


def test_calibration_is_the_quarter_of_motorcycle_perfect():
    calib = motorcycle_calib()
    assert calib["focal"] == pytest.approx(3979.911 / 4) and calib["doffs"] == pytest.approx(124.343 / 4)
    assert calib["baseline"] == 193.001 and (calib["width"], calib["height"]) == (741, 500)
    assert calib["cam1"][0, 2] - calib["cam0"][0, 2] == pytest.approx(calib["doffs"])
    assert (calib["ndisp"], calib["vmin"], calib["vmax"]) == (68, 5.0, 62.0)


def test_shipped_disparity_agrees_with_the_full_size_bounds(pair):
    _, disparity = pair
    known = disparity[~disparity.isnan()]
    full = known * 4  # back to full-size pixels
    assert full.min() >= MOTORCYCLE_FULL_CALIB["vmin"] and full.max() <= MOTORCYCLE_FULL_CALIB["vmax"]
    assert full.max() < MOTORCYCLE_FULL_CALIB["ndisp"]
    # depth from the quarter calibration equals depth from the full one at 4x the disparity
    calib = motorcycle_calib()
    quarter = calib["baseline"] * calib["focal"] / (known + calib["doffs"])
    full_depth = 193.001 * 3979.911 / (full + 124.343)
    torch.testing.assert_close(quarter.double(), full_depth.double(), rtol=1e-6, atol=0)


def test_ground_truth_is_left_referenced_disparity(pair):
    views, disparity = pair
    right_error = photometric_error(views[0], views[1], disparity)
    for shift in (-2.0, 2.0):
        assert right_error < 0.6 * photometric_error(views[0], views[1], disparity + shift)
    assert right_error < 0.05


def test_without_lighting_ev0_is_the_original(pair):
    views, _ = pair
    item = sample_motorcycle({"lighting": None})
    assert torch.equal(item["stereo"][1], views)
    single = sample_motorcycle({"evs": None})
    assert single["stereo"].shape == (1, 2, 3, 500, 741) and torch.equal(single["stereo"][0], views)


def test_lit_scene_every_exposure_loses_detail_somewhere(default_item):
    left = default_item["stereo"][:, 0]
    width = left.shape[-1]
    for exposure in left:
        dark = (exposure.amax(0) <= 8 / 255).float()
        clipped = (exposure.amax(0) >= 254 / 255).float()
        lost = torch.maximum(dark, clipped).mean(0)  # per column
        assert lost.max() > 0.3  # some columns lose a third of their pixels
    dark_side, bright_side = left[:, :, :, : width // 4].mean(), left[:, :, :, -width // 4 :].mean()
    assert dark_side < bright_side  # the ramp runs from dark (left) to bright (right)


def test_lighting_follows_the_scene_into_the_right_view(pair):
    views, disparity = pair
    options = dict(linear_input=False, noise=False, quantize=False)
    unlit = simulate_stereo_exposures(views, [0.0], **options)[0]
    fields = stereo_illumination("ramp", disparity, stops=6.0)[0]
    lit = simulate_stereo_exposures(views, [-1.0], illumination=fields, **options)[0]
    same_field = simulate_stereo_exposures(views, [-1.0], illumination=fields[:1], **options)[0]
    error_unlit = photometric_error(unlit[0], unlit[1], disparity)
    error_lit = photometric_error(lit[0], lit[1], disparity)
    error_same = photometric_error(same_field[0], same_field[1], disparity)
    assert error_lit < 1.25 * error_unlit and error_same > 1.5 * error_lit


def test_conditions_and_the_dataset(default_item):
    named = sample_motorcycle({"condition": "ramp6_srgb_ev2"})  # the default scene, by name: same draw
    assert torch.equal(named["stereo"], default_item["stereo"])
    five = ExposureSettings.create(evs=(0.0,), lighting=None, condition="window8_filmic_n5")
    assert five.evs == (-3.0, -1.5, 0.0, 1.5, 3.0) and (five.lighting, five.response) == ("window", "filmic")
    dataset = MotorcycleSample()
    assert len(dataset) == 1 and torch.equal(dataset[0]["stereo"], default_item["stereo"])
    with pytest.raises(IndexError):
        dataset[1]
    with pytest.raises(ValueError, match="condition must be one of"):
        sample_motorcycle({"condition": "sunset"})


def test_exposure_node_is_laid_over_each_data_sets_default():
    # a mapping changes only what it names: the sample keeps its ramp, a bracket keeps no lighting
    sample = exposure_settings({"evs": [-1, 1]}, MOTORCYCLE_EXPOSURE)
    assert sample.evs == (-1.0, 1.0) and sample.lighting == "ramp" and sample.stops == 6.0
    plain = exposure_settings({"response": "gamma", "noise": False}, BRACKET)
    assert plain.lighting is None and plain.response == "gamma" and plain.noise is False
    assert exposure_settings(None, BRACKET) is BRACKET and exposure_settings(sample, BRACKET) is sample
    # a condition wins over the fields given beside it
    named = exposure_settings({"condition": "diagonal5_srgb_ev1", "lighting": "spot"}, MOTORCYCLE_EXPOSURE)
    assert (named.lighting, named.stops, named.evs) == ("diagonal", 5.0, (-1.0, 0.0, 1.0))


def test_exposure_node_errors_name_the_offender():
    with pytest.raises(ValueError, match="^exposure.ev is not an exposure setting.*got \\['ev'\\]"):
        exposure_settings({"ev": [0.0]}, BRACKET)
    with pytest.raises(TypeError, match="exposure must be ExposureSettings"):
        exposure_settings([-2.0, 0.0, 2.0], BRACKET)
    with pytest.raises(TypeError, match="^exposure.evs must be a sequence"):
        exposure_settings({"evs": 2.0}, BRACKET)
    with pytest.raises(TypeError, match="^exposure.evs must be a sequence.*'a'"):
        exposure_settings({"evs": ["a", "b"]}, BRACKET)
    with pytest.raises(TypeError, match="^exposure.stops must be a number"):
        exposure_settings({"stops": "abc"}, BRACKET)
    with pytest.raises(ValueError, match="^exposure.condition must be one of"):
        exposure_settings({"condition": "nope"}, BRACKET)
    # NumPy numbers are numbers
    assert exposure_settings({"evs": np.array([-1.0, 1.0]).tolist(), "stops": np.float32(4)}, BRACKET).stops == 4.0
