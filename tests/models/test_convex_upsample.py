"""Convex upsampling: weights that sum to one, outputs within their neighbours' range, the layout, gradients."""

import pytest
import torch
import torch.nn.functional as F

from mestereo.models.convex_upsample import ConvexUpsample, convex_upsample


def _by_loop(x, mask, f):
    """Reference: each fine pixel as the softmax-weighted sum of its 3x3 coarse neighbours (border replicated)."""
    b, c, h, w = x.shape
    padded = F.pad(x, (1, 1, 1, 1), mode="replicate")
    logits = mask.view(b, 9, f, f, h, w)
    out = torch.zeros(b, c, h * f, w * f, dtype=x.dtype)
    for y in range(h):
        for xx in range(w):
            for i in range(f):
                for j in range(f):
                    weights = logits[:, :, i, j, y, xx].softmax(dim=1)  # (B, 9)
                    patch = padded[:, :, y:y + 3, xx:xx + 3].reshape(b, c, 9)
                    out[:, :, y * f + i, xx * f + j] = (patch * weights[:, None]).sum(-1)
    return out


@pytest.mark.parametrize("factor", [1, 2, 3])
def test_equals_a_per_pixel_loop(factor):
    x = torch.randn(2, 3, 3, 4, dtype=torch.float64)
    mask = torch.randn(2, 9 * factor**2, 3, 4, dtype=torch.float64)
    torch.testing.assert_close(convex_upsample(x, mask, factor), _by_loop(x, mask, factor))


def test_output_lies_within_the_neighbours_range_and_constants_stay():
    x = torch.randn(1, 1, 5, 6)
    mask = torch.randn(1, 9 * 16, 5, 6) * 5
    up = convex_upsample(x, mask, 4)
    neighbours = F.unfold(F.pad(x, (1, 1, 1, 1), mode="replicate"), 3).view(1, 9, 5, 6)
    low = neighbours.amin(1).repeat_interleave(4, -2).repeat_interleave(4, -1)
    high = neighbours.amax(1).repeat_interleave(4, -2).repeat_interleave(4, -1)
    assert bool(((up >= low[:, None] - 1e-6) & (up <= high[:, None] + 1e-6)).all())
    flat = torch.full((1, 2, 3, 3), 7.0)
    torch.testing.assert_close(convex_upsample(flat, torch.randn(1, 36, 3, 3), 2), torch.full((1, 2, 6, 6), 7.0))


def test_a_one_hot_mask_copies_one_side_of_an_edge():
    x = torch.tensor([[[[1.0, 1.0, 9.0, 9.0]]]]).expand(1, 1, 3, 4).contiguous()
    mask = torch.full((1, 9, 2, 2, 3, 4), -50.0)
    mask[:, 4] = 50.0  # all weight on the centre neighbour: nearest-neighbour upsampling, no blend
    up = convex_upsample(x, mask.view(1, 36, 3, 4), 2)
    assert set(up.unique().tolist()) == {1.0, 9.0}


def test_module_scales_disparities_and_starts_as_a_box_filter():
    up = ConvexUpsample(4, 2)
    d = torch.rand(1, 1, 3, 5)
    box = F.avg_pool2d(F.pad(d, (1, 1, 1, 1), mode="replicate"), 3, stride=1)
    torch.testing.assert_close(up(d, torch.rand(1, 4, 3, 5)), 2 * box.repeat_interleave(2, -2).repeat_interleave(2, -1))


def test_gradcheck_float64():
    x = torch.randn(1, 2, 2, 3, dtype=torch.float64, requires_grad=True)
    mask = torch.randn(1, 36, 2, 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, m: convex_upsample(a, m, 2), (x, mask))


def test_bad_input():
    with pytest.raises(ValueError, match=r"mask must have shape \(1, 36, 2, 3\)"):
        convex_upsample(torch.rand(1, 1, 2, 3), torch.rand(1, 9, 2, 3), 2)
    with pytest.raises(ValueError, match="factor must be a positive integer"):
        convex_upsample(torch.rand(1, 1, 2, 3), torch.rand(1, 9, 2, 3), 0)
    with pytest.raises(TypeError, match="x must be a floating-point tensor"):
        convex_upsample(torch.ones(1, 1, 2, 3, dtype=torch.long), torch.rand(1, 9, 2, 3), 1)
