"""ScaledStereo: a network run at a lower resolution, its disparity brought back in input pixels."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from mestereo.models.scaled import ScaledStereo


class MeanShift(nn.Module):
    """A differentiable stand-in network: disparity = 4 × the left view's grey level (pixels of its input)."""

    def forward(self, pair):
        return 4.0 * pair[:, 0].mean(dim=1, keepdim=True)


@pytest.mark.parametrize(("scale", "width", "ratio"), [(0.5, None, 2.0), (1.0, 16, 2.0), (0.25, None, 4.0)])
def test_a_constant_disparity_comes_back_in_input_pixels(scale, width, ratio):
    pair = torch.full((2, 2, 3, 24, 32), 0.5)
    out = ScaledStereo(MeanShift(), scale, width)(pair)
    assert out.shape == (2, 1, 24, 32)
    # 2 px at the small size is 2 × (input width / small width) px of the input
    torch.testing.assert_close(out, torch.full_like(out, 2.0 * ratio))


def test_scale_one_and_a_wider_width_run_the_network_as_it_is():
    pair = torch.rand(1, 2, 3, 20, 28)
    net = MeanShift()
    torch.testing.assert_close(ScaledStereo(net)(pair), net(pair))
    torch.testing.assert_close(ScaledStereo(net, width=100)(pair), net(pair))


@pytest.mark.parametrize(("width", "scale", "ratio"),
                         [(760, 1.0, 1.0), (1536, 1.0, 2.0), (3072, 1.0, 4.0), (1536, 0.5, 4.0)])
def test_reach_runs_each_input_at_the_size_that_keeps_sgbms_range_for_its_width_in_reach(width, scale, ratio):
    # SGBM's range for W px: W / 8 rounded up to 16 (96 for 760, 192 for 1536, 384 for 3072); a reach of 96 px
    pair = torch.full((1, 2, 3, 4, width), 0.5)
    out = ScaledStereo(MeanShift(), scale, reach=96)(pair)
    assert out.shape == (1, 1, 4, width)
    torch.testing.assert_close(out, torch.full_like(out, 2.0 * ratio))


def test_gradcheck_float64():
    pair = torch.rand(1, 2, 3, 8, 12, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(ScaledStereo(MeanShift(), 0.5), (pair,), fast_mode=True)


@pytest.mark.parametrize(("args", "error", "words"), [
    ((MeanShift(), 0.0), ValueError, "scale must be in (0, 1]"),
    ((MeanShift(), 1.5), ValueError, "scale must be in (0, 1]"),
    ((MeanShift(), float("nan")), ValueError, "scale must be in (0, 1]"),
    ((MeanShift(), "half"), TypeError, "scale must be a real number"),
    ((MeanShift(), 1.0, 0), ValueError, "width must be a positive integer"),
    ((MeanShift(), 1.0, 2.5), ValueError, "width must be a positive integer"),
    ((lambda pair: pair, 0.5), TypeError, "net must be an nn.Module"),
    ((MeanShift(), 1.0, None, 0.0), ValueError, "reach must be a positive number of pixels"),
    ((MeanShift(), 1.0, None, "far"), TypeError, "reach must be a real number"),
])
def test_bad_arguments_are_named(args, error, words):
    with pytest.raises(error, match=words.replace("(", r"\(").replace("]", r"\]")):
        ScaledStereo(*args)


def test_a_pair_of_the_wrong_shape_is_named():
    with pytest.raises(ValueError, match=r"pair must have shape \(B,V,C,H,W\)"):
        ScaledStereo(MeanShift(), 0.5)(torch.rand(1, 3, 20, 28))
