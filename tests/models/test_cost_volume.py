"""CostVolume: its checks, the encoder that makes it, and the cost head that reads it in input pixels."""

import dataclasses

import pytest
import torch

from mestereo.models import DualEncoder
from mestereo.models.correlation import correlation_1d
from mestereo.models.cost_head import CostVolumeHead, soft_argmax
from mestereo.models.cost_volume import CostVolume


def test_holds_its_scores_and_units():
    values = torch.rand(2, 7, 3, 5)
    volume = CostVolume(values, spacing=8.0, level=2)
    assert volume.values is values and volume.candidates == 7 and volume.spacing == 8.0 and volume.level == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        volume.spacing = 4.0  # the units cannot drift away from the scores


@pytest.mark.parametrize("values, error, match", [
    (torch.rand(7, 3, 5), ValueError, r"values must have shape \(B,D,H,W\)"),
    (torch.rand(1, 2, 7, 3, 5), ValueError, r"values must have shape \(B,D,H,W\)"),
    (torch.rand(2, 0, 3, 5), ValueError, "D >= 1"),
    (torch.ones(2, 7, 3, 5, dtype=torch.int64), TypeError, "floating-point"),
    ([[1.0]], TypeError, "torch.Tensor"),
])
def test_bad_values(values, error, match):
    with pytest.raises(error, match=match):
        CostVolume(values, spacing=4.0, level=1)


@pytest.mark.parametrize("spacing", [0, -4.0, float("nan"), float("inf"), True, "4"])
def test_bad_spacing(spacing):
    with pytest.raises(ValueError, match="spacing must be a finite positive number"):
        CostVolume(torch.rand(1, 3, 2, 2), spacing=spacing, level=1)


@pytest.mark.parametrize("level", [-1, 1.5, False])
def test_bad_level(level):
    with pytest.raises(ValueError, match="level"):
        CostVolume(torch.rand(1, 3, 2, 2), spacing=4.0, level=level)


def test_head_reads_the_volume_in_input_pixels():
    values = torch.full((1, 5, 2, 3), -30.0)
    values[:, 3] = 30.0  # every pixel: candidate 3
    head = CostVolumeHead(5, channels=4, layers=1).eval()  # zero-initialised: the raw scores' soft arg-max
    with torch.no_grad():
        for spacing, level in ((2.0, 0), (4.0, 1), (8.0, 2)):
            out = head(CostVolume(values, spacing=spacing, level=level))
            torch.testing.assert_close(out, torch.full((1, 1, 2, 3), 3 * spacing))
        torch.nn.init.normal_(head.scores.weight, std=0.5)  # a head that changes the scores
        volume = CostVolume(torch.randn(2, 5, 4, 6), spacing=4.0, level=1)
        torch.testing.assert_close(head(volume), soft_argmax(head.logits(volume.values)) * 4)


def test_encoder_hands_over_each_levels_volume(tiny_encoder_kwargs):
    dual = DualEncoder(1, correlation_levels=[1, 2], max_disparity=40, **tiny_encoder_kwargs).eval()
    left, right = torch.rand(1, 1, 64, 96), torch.rand(1, 1, 64, 96)
    with torch.no_grad():
        features, volumes = dual.encode(left, right)
        f_l, f_r = dual.left(left), dual.right(right)
        plain = dual(left, right)
    assert sorted(volumes) == [1, 2]
    # 40 px of the input: 10 candidates 4 px apart at 1/4, 5 candidates 8 px apart at 1/8
    for level, candidates, spacing in ((1, 10, 4.0), (2, 5, 8.0)):
        volume = volumes[level]
        assert (volume.level, volume.spacing, volume.candidates) == (level, spacing, candidates)
        assert volume.values.shape == (1, candidates, 64 // spacing, 96 // spacing)
        torch.testing.assert_close(volume.values, correlation_1d(f_l[level], f_r[level], candidates))
        # the decoder still gets the volume as the last channels of its level's features
        assert torch.equal(features[level][:, -candidates:], volume.values)
    assert all(torch.equal(a, b) for a, b in zip(features, plain, strict=True))
    assert DualEncoder(1, **tiny_encoder_kwargs).encode(left, right)[1] == {}
