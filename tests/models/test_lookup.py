"""The local cost lookup against a per-pixel loop; the warped-feature cost against integer shifts."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.models.lookup import lookup_cost
from mestereo.models.refinement import warp_cost


def _lookup_by_loop(volume, disparity, radius):
    b, d, h, w = volume.shape
    out = torch.zeros(b, 2 * radius + 1, h, w, dtype=volume.dtype)
    for n in range(b):
        for y in range(h):
            for x in range(w):
                for k in range(2 * radius + 1):
                    p = float(disparity[n, 0, y, x]) + k - radius
                    low = math.floor(p)

                    def at(i, n=n, y=y, x=x):
                        return float(volume[n, i, y, x]) if 0 <= i < d else 0.0

                    out[n, k, y, x] = at(low) * (1 - (p - low)) + at(low + 1) * (p - low)
    return out


@settings(max_examples=25, deadline=None)
@given(candidates=st.integers(1, 9), radius=st.integers(0, 4), seed=st.integers(0, 2**16))
def test_equals_a_per_pixel_loop(candidates, radius, seed):
    g = torch.Generator().manual_seed(seed)
    volume = torch.randn(2, candidates, 2, 3, generator=g, dtype=torch.float64)
    disparity = torch.rand(2, 1, 2, 3, generator=g, dtype=torch.float64) * (candidates + 6) - 3
    torch.testing.assert_close(lookup_cost(volume, disparity, radius), _lookup_by_loop(volume, disparity, radius))


def test_integer_positions_read_the_candidates():
    volume = torch.arange(6.0).view(1, 6, 1, 1)
    torch.testing.assert_close(lookup_cost(volume, torch.full((1, 1, 1, 1), 2.0), 2).flatten(),
                               torch.tensor([0.0, 1.0, 2.0, 3.0, 4.0]))


def test_gradcheck_float64_in_volume_and_disparity():
    volume = torch.randn(1, 5, 2, 2, dtype=torch.float64, requires_grad=True)
    disparity = (torch.rand(1, 1, 2, 2, dtype=torch.float64) * 3 + 0.3).requires_grad_()
    assert torch.autograd.gradcheck(lambda v, d: lookup_cost(v, d, 1), (volume, disparity))


def test_bad_input():
    with pytest.raises(ValueError, match="radius must be a non-negative integer"):
        lookup_cost(torch.rand(1, 4, 2, 2), torch.rand(1, 1, 2, 2), -1)
    with pytest.raises(ValueError, match="disparity must have shape"):
        lookup_cost(torch.rand(1, 4, 2, 2), torch.rand(1, 1, 3, 2), 1)


def test_warp_cost_peaks_at_the_true_shift():
    g = torch.Generator().manual_seed(0)
    right = torch.nn.functional.normalize(torch.randn(1, 16, 5, 30, generator=g), dim=1)
    left = torch.roll(right, 4, dims=-1)  # true disparity 4
    cost = warp_cost(left, right, torch.full((1, 1, 5, 30), 3.0), 2)  # estimate 3: the peak is at k = +1
    assert bool((cost[..., 8:].argmax(1) == 3).all())
    # integer offsets read the right view exactly, as a shift would
    exact = (left * torch.roll(right, 4, dims=-1)).mean(1)
    torch.testing.assert_close(cost[:, 3, :, 8:], exact[..., 8:])
