"""The one camera model (mestereo.sensor) that the exposure simulation and the SNR confidence share."""

import ast
from pathlib import Path

import pytest
import torch
from kornia.color import linear_rgb_to_rgb, rgb_to_linear_rgb

import mestereo.data.exposure as exposure
import mestereo.fusion.confidence as confidence
from mestereo import sensor
from mestereo.data import simulate_exposures

GAIN = (0.299**2 + 0.587**2 + 0.114**2) ** 0.5


def _grey_levels(dtype=torch.float32):
    return torch.linspace(0, 1, 1001, dtype=dtype).view(1, 1, 1, 1001)


def _old_recorded_noise(g, response, gamma, full_well=2000.0, read_noise=3.0):
    """The noise model as the confidence module wrote it before it shared mestereo.sensor."""

    def rgb(f, x):
        return f(x.expand(*x.shape[:-3], 3, *x.shape[-2:]))[..., :1, :, :]

    if response == "srgb":
        inverse, forward = (lambda x: rgb(rgb_to_linear_rgb, x)), (lambda x: rgb(linear_rgb_to_rgb, x))
    else:
        inverse, forward = (lambda x: x.clamp_min(0) ** gamma), (lambda x: x.clamp_min(0) ** (1.0 / gamma))
    s = inverse(g).clamp(0, 1)
    sigma_s = (s / full_well + (read_noise / full_well) ** 2).sqrt() * GAIN
    up = forward((s + sigma_s).clamp(max=1.0))
    down = forward((s - sigma_s).clamp(min=0.0))
    return (((up - down) / 2) ** 2 + (1.0 / (255.0 * 12.0**0.5)) ** 2).sqrt()


def test_data_and_fusion_use_the_same_model():
    assert exposure.noise_std is sensor.noise_std
    assert exposure.camera_response is sensor.camera_response
    assert exposure.quantize_8bit is sensor.quantize_8bit
    assert confidence.expected_noise_std is sensor.recorded_noise_std
    assert confidence.FULL_WELL == exposure.DEFAULT_FULL_WELL == 2000.0
    assert confidence.READ_NOISE == exposure.DEFAULT_READ_NOISE == 3.0


@pytest.mark.parametrize(("response", "gamma"), [("srgb", 2.2), ("gamma", 1.0), ("gamma", 2.2), ("gamma", 2.6)])
def test_recorded_noise_is_bit_identical_to_the_former_confidence_model(response, gamma):
    g = _grey_levels()
    ours = sensor.recorded_noise_std(g, response=response, gamma=gamma)
    assert torch.equal(ours, _old_recorded_noise(g, response, gamma))
    # and through the measure that uses it
    images = simulate_exposures(torch.rand(1, 3, 20, 24, generator=torch.Generator().manual_seed(1)), (-2.0, 0.0))
    snr = confidence.signal_to_noise(images, 5, response=response, gamma=gamma)
    assert snr.shape == (1, 2, 1, 20, 24) and snr.isfinite().all()


def test_camera_response_one_channel_equals_each_channel_of_three():
    x = torch.rand(2, 1, 5, 7)
    for response in sensor.RESPONSES:
        three = sensor.camera_response(x.expand(2, 3, 5, 7).contiguous(), response)
        assert torch.equal(sensor.camera_response(x, response), three[:, :1])
    x3 = x.expand(2, 3, 5, 7)
    assert torch.equal(sensor.camera_response(x3, "srgb"), linear_rgb_to_rgb(x3))
    with pytest.raises(ValueError, match=r"shape \(\*, 3, H, W\) or \(\*, 1, H, W\), got \(2, 2, 5, 7\)"):
        sensor.camera_response(torch.rand(2, 2, 5, 7), "srgb")


@pytest.mark.parametrize(("response", "gamma"), [("srgb", 2.2), ("gamma", 2.2)])
def test_inverse_response_undoes_the_response(response, gamma):
    x = torch.linspace(0, 1, 257, dtype=torch.float64).view(1, 1, 1, 257)
    back = sensor.inverse_camera_response(sensor.camera_response(x, response, gamma), response, gamma)
    torch.testing.assert_close(back, x, rtol=0, atol=1e-12)


def test_only_invertible_responses_feed_the_noise_model():
    with pytest.raises(ValueError, match="response must be one of .*'filmic'"):
        sensor.check_invertible_response("filmic")
    with pytest.raises(ValueError, match="response must be one of"):
        sensor.recorded_noise_std(_grey_levels(), response="filmic")


def test_recorded_noise_is_the_linear_noise_for_a_linear_response():
    # gamma 1: the response is the identity, so the noise is the sensor's (luma) plus the rounding's
    g = torch.linspace(0.01, 0.9, 9, dtype=torch.float64).view(1, 1, 1, 9)
    ref = ((g / 2000.0 + (3.0 / 2000.0) ** 2) * GAIN**2 + 1.0 / (255.0**2 * 12.0)).sqrt()
    torch.testing.assert_close(sensor.recorded_noise_std(g, response="gamma", gamma=1.0), ref, rtol=1e-12, atol=0)


@pytest.mark.parametrize("response", ["srgb", "gamma"])
def test_recorded_noise_gradcheck(response):
    g = torch.linspace(0.05, 0.95, 6, dtype=torch.float64).view(1, 1, 1, 6).requires_grad_()
    assert torch.autograd.gradcheck(lambda x: sensor.recorded_noise_std(x, response=response), (g,))


def test_sensor_module_sits_at_the_ground_rank():
    # it may import the standard library, torch and kornia only: data and fusion both import it
    tree = ast.parse(Path(sensor.__file__).read_text())
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            roots.add(node.module.split(".")[0])
    assert roots <= {"__future__", "collections", "kornia", "torch"}, roots
