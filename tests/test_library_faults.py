"""Bad input to the library: a ValueError/TypeError naming the argument, or the right result."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from mestereo import DisparityFusion, ExposureFusion, StereoFusionPipeline, WellExposedness
from mestereo._checks import check_range
from mestereo.data.calib import check_calib, check_depth_range, fit_calib, parse_calib
from mestereo.data.errors import DataFileError
from mestereo.data.folder import StereoFolder
from mestereo.data.middlebury import Middlebury2006
from mestereo.fusion.parameters import PositiveScalar

sys.path.insert(0, str(Path(__file__).parent / "data"))
from ondisk import save_png, write_2006_scene  # noqa: E402


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


class Flat(nn.Module):
    def forward(self, pair):
        return pair.new_full((pair.shape[0], 1, *pair.shape[-2:]), 4.0)


# --- constructors name their argument -------------------------------------------------------------

@pytest.mark.parametrize("name", ["contrast", "exposure", "sigma", "consistency", "snr", "confidence", "tau"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1.0])
def test_fusion_values_name_the_argument(name, value):
    if name in ("sigma", "tau") and value == -1.0:
        match = f"{name} must be positive"
    else:
        match = name
    with pytest.raises(ValueError, match=match):
        DisparityFusion(**{name: value})


@pytest.mark.parametrize("value", ["abc", None, True])
@pytest.mark.parametrize("make", [lambda v: DisparityFusion(sigma=v), lambda v: ExposureFusion(sigma=v),
                                  lambda v: WellExposedness(sigma=v)])
def test_a_sigma_that_is_not_a_number_is_a_type_error(make, value):
    with pytest.raises(TypeError, match="sigma must be a real number"):
        make(value)


def test_positive_scalar_takes_a_scalar_tensor_and_names_itself():
    assert PositiveScalar(torch.tensor(0.5), name="w")().item() == pytest.approx(0.5)
    with pytest.raises(ValueError, match="w must be finite"):
        PositiveScalar(float("nan"), name="w")


@pytest.mark.parametrize(("backend", "fusion", "word"), [(None, DisparityFusion(), "backend"),
                                                         (Flat(), None, "fusion"),
                                                         (Flat(), nn.Identity(), "fusion")])
def test_pipeline_names_what_is_missing(backend, fusion, word):
    with pytest.raises(TypeError, match=f"^{word} must be an nn.Module"):
        StereoFusionPipeline(backend, fusion)


# --- one behaviour for negative disparities -------------------------------------------------------

@pytest.mark.parametrize("method", ["pyramid", "median"])
def test_negative_disparities_fuse_to_zero_with_either_method(method):
    torch.manual_seed(0)
    fusion = DisparityFusion(method=method)
    images = torch.rand(1, 3, 3, 16, 20)
    negative = -1 - 5 * torch.rand(1, 3, 1, 16, 20)
    assert torch.equal(fusion(negative, images), torch.zeros(1, 1, 16, 20))
    mixed = negative.clone()
    mixed[..., :10] = 7.0  # the positive half: every exposure agrees: 7 there, up to the blend across the edge
    out = fusion(mixed, images)
    assert (out >= 0).all()
    assert torch.allclose(out[..., 2:6], torch.full_like(out[..., 2:6], 7.0), atol=1e-2)


# --- meta tensors: shape checks only ---------------------------------------------------------------

def test_value_checks_skip_meta_tensors_but_shape_checks_stay():
    check_range(torch.empty(1, 3, 4, 4, device="meta"), "x")
    fused = DisparityFusion()(torch.empty(1, 3, 1, 16, 20, device="meta"), torch.empty(1, 3, 3, 16, 20, device="meta"))
    assert fused.shape == (1, 1, 16, 20) and fused.is_meta
    image = ExposureFusion()(torch.empty(1, 3, 3, 16, 20, device="meta"))
    assert image.shape == (1, 3, 16, 20)
    pipe = StereoFusionPipeline(Flat(), DisparityFusion())
    assert pipe(torch.empty(1, 3, 2, 3, 16, 20, device="meta")).shape == (1, 1, 16, 20)
    with pytest.raises(ValueError, match="images must have shape"):
        DisparityFusion()(torch.empty(1, 3, 1, 16, 20, device="meta"), torch.empty(1, 3, 16, 20, device="meta"))


# --- the network and other dtypes ------------------------------------------------------------------

@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16, torch.float64])
def test_du2cnn_converts_other_dtypes_to_its_own(dtype):
    from mestereo.models.pretrained import pretrained_du2cnn

    net = pretrained_du2cnn(scale=1.0)
    pair = torch.rand(1, 2, 3, 32, 48)
    with torch.no_grad():
        reference = net(pair)
        out = net(pair.to(dtype))
    assert out.dtype == dtype and out.shape == reference.shape
    # the same network on the input rounded to dtype: only that rounding (and the output's) differs
    with torch.no_grad():
        rounded = net(pair.to(dtype).float())
    assert torch.allclose(out.float(), rounded, atol=0.05 * rounded.abs().max().item() + 1e-3)


def test_du2cnn_refuses_integer_pairs_by_name():
    from mestereo.models.pretrained import pretrained_du2cnn

    with pytest.raises(TypeError, match="pair"):
        pretrained_du2cnn(scale=1.0)(torch.zeros(1, 2, 3, 32, 48, dtype=torch.uint8))


# --- calibration -------------------------------------------------------------------------------------

GOOD = "cam0=[100 0 30; 0 100 20; 0 0 1]\ndoffs=4\nbaseline=120\nwidth=64\nheight=48\n"


@pytest.mark.parametrize(("text", "field"), [
    (GOOD.replace("baseline=120", "baseline=-120"), "baseline must be positive"),
    (GOOD.replace("baseline=120", "baseline=0"), "baseline must be positive"),
    (GOOD.replace("cam0=[100 0", "cam0=[-100 0"), "focal must be positive"),
    (GOOD.replace("cam0=[100 0", "cam0=[0 0"), "focal must be positive"),
    (GOOD.replace("doffs=4", "doffs=nan"), "doffs must be finite"),
    (GOOD.replace("baseline=120", "baseline=inf"), "baseline must be finite"),
    (GOOD.replace("doffs=4", "doffs=-500") + "ndisp=64\n", "doffs=-500.0 makes d + doffs <= 0"),
])
def test_calibration_that_gives_no_depth_names_file_and_field(text, field):
    with pytest.raises(DataFileError, match="^" + re.escape(f"calib.txt: {field}")):
        check_calib(parse_calib(text), "calib.txt")


def test_doffs_that_makes_every_depth_non_positive_is_refused():
    disparity = torch.tensor([[[2.0, float("nan"), 9.0]]])
    check_depth_range(disparity, {"doffs": -8.0})  # one pixel (9 - 8 > 0) has a depth
    with pytest.raises(ValueError, match="doffs=-9.0"):
        check_depth_range(disparity, {"doffs": -9.0})


def test_a_calibration_of_larger_images_is_scaled_to_them(caplog):
    calib = parse_calib(GOOD.replace("width=64", "width=128").replace("height=48", "height=96")
                        .replace("100 0 30; 0 100 20", "200 0 60; 0 200 40").replace("doffs=4", "doffs=8"))
    fitted = fit_calib(calib, (48, 64), "calib.txt")
    expected = parse_calib(GOOD)
    assert fitted["focal"] == expected["focal"] and fitted["doffs"] == expected["doffs"]
    assert torch.equal(fitted["cam0"], expected["cam0"]) and fitted["baseline"] == 120
    assert (fitted["width"], fitted["height"]) == (64, 48)
    assert "calib.txt: calibrated for 128x96 images, scaled by 0.5" in caplog.text
    with pytest.raises(DataFileError, match="another aspect ratio"):
        fit_calib(calib, (48, 100), "calib.txt")


def test_explicit_left_as_one_string_is_refused(tmp_path):
    image = save_png(tmp_path / "a.png", np.zeros((20, 30, 3), np.uint8))
    with pytest.raises(ValueError, match="left must be a list of image files"):
        StereoFolder(left=str(image), right=[str(image)])


def test_a_16_bit_middlebury_2006_disparity_is_refused(tmp_path):
    write_2006_scene(tmp_path / "Aloe", height=20, width=9)
    save_png(tmp_path / "Aloe" / "disp1.png", np.full((20, 9), 4000, np.uint16))
    with pytest.raises(DataFileError, match="disp1.png: a Middlebury 2005/2006 disparity PNG is 8-bit"):
        Middlebury2006(tmp_path, illumination=1, scale="third")[0]
