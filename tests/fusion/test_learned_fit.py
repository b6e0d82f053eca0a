"""Fitting the learned fusion: its objectives against hand values, and a fit that learns which exposure is right."""

import math

import pytest
import torch

from mestereo import LearnedFusion
from mestereo.fusion.fit import (
    FusionSample,
    fit_learned_fusion,
    fit_residual,
    fusion_error,
    learned_loss,
    learned_samples,
)

NAN = float("nan")


def test_mixture_is_the_expected_cost_of_the_pick():
    d = torch.tensor([1.0, 5.0, NAN]).view(3, 1, 1, 1)
    w = torch.tensor([0.25, 0.75, 0.0]).view(3, 1, 1, 1)
    gt = torch.full((1, 1, 1), 4.0)
    t, temp, lam = 2.0, 0.5, 0.1
    cost = lambda e: 1 / (1 + math.exp(-(e - t) / temp)) + lam * e  # noqa: E731
    expected = 0.25 * cost(3.0) + 0.75 * cost(1.0)
    got = learned_loss(w, d, gt, "mixture", t, temp, lam).item()
    assert got == pytest.approx(expected, rel=1e-6)


def test_blend_is_the_cost_of_the_weighted_mean():
    d = torch.tensor([1.0, 5.0]).view(2, 1, 1, 1)
    w = torch.tensor([0.5, 0.5]).view(2, 1, 1, 1)
    e = abs(3.0 - 4.0)
    expected = 1 / (1 + math.exp(-(e - 2.0) / 0.5)) + 0.05 * e
    assert learned_loss(w, d, torch.full((1, 1, 1), 4.0), "blend").item() == pytest.approx(expected, rel=1e-6)


def test_oracle_cross_entropy_on_the_pixels_where_exposures_differ():
    # pixel 0: exposure 1 is the oracle (errors 3 and 0); pixel 1: both equally off, not informative
    d = torch.tensor([[1.0, 6.0], [4.0, 6.0]]).view(2, 1, 1, 2)
    w = torch.tensor([[0.2, 0.5], [0.8, 0.5]]).view(2, 1, 1, 2)
    gt = torch.tensor([[4.0, 8.0]]).view(1, 1, 2)
    assert learned_loss(w, d, gt, "oracle_ce").item() == pytest.approx(-math.log(0.8), rel=1e-6)
    with pytest.raises(ValueError, match="objective"):
        learned_loss(w, d, gt, "nonsense")


def test_no_known_pixel_gives_zero_with_a_gradient():
    w = torch.full((2, 1, 3, 3), 0.5, requires_grad=True)
    loss = learned_loss(w, torch.rand(2, 1, 3, 3), torch.full((1, 3, 3), NAN))
    loss.backward()
    assert loss.item() == 0 and w.grad is not None


def _scenes(count, seed):
    """Two exposures; the one whose image is well exposed has the right disparity, the other is off by 6 px.
    Which one is right changes from pixel to pixel, so only the images tell."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(count):
        gt = 5 + 10 * torch.rand(1, 24, 32, generator=g)
        first_right = torch.rand(1, 24, 32, generator=g) < 0.5
        good = 0.5 + 0.05 * torch.rand(3, 24, 32, generator=g)
        bad = 0.99 * torch.ones(3, 24, 32)
        images = torch.stack([torch.where(first_right, good, bad), torch.where(first_right, bad, good)])
        d = torch.stack([torch.where(first_right, gt, gt + 6), torch.where(first_right, gt + 6, gt)])
        out.append(FusionSample(d, images, gt, d.clone()))
    return out


@pytest.mark.parametrize("objective", ["mixture", "oracle_ce"])
def test_a_short_fit_learns_which_exposure_is_right(objective):
    torch.manual_seed(0)
    fusion = LearnedFusion(fill=False)
    train, held_out = _scenes(4, 0), _scenes(2, 1)
    before = fusion_error(fusion, held_out)
    history = fit_learned_fusion(fusion, learned_samples(fusion, train), steps=40, lr=2e-2, batch=2,
                                 objective=objective, crop=(16, 16))
    assert len(history) == 40 and history[-1] < history[0]
    after = fusion_error(fusion, held_out)
    assert after < 0.1 < before


def _biased_scenes(count, seed):
    """Two exposures that agree and are both 3 px too far: no weighting can fix that, a residual can."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(count):
        gt = 8 + 4 * torch.rand(1, 24, 32, generator=g)
        d = torch.stack([gt + 3 + 0.1 * torch.randn(1, 24, 32, generator=g) for _ in range(2)])
        out.append(FusionSample(d, torch.rand(2, 3, 24, 32, generator=g), gt, d.clone()))
    return out


def test_a_residual_fit_removes_a_bias_that_no_weighting_can():
    torch.manual_seed(0)
    fusion = LearnedFusion(fill=False, residual=True, method="mean")
    net = {k: v.clone() for k, v in fusion.net.state_dict().items()}
    train, held_out = _biased_scenes(4, 0), _biased_scenes(2, 1)
    before = fusion_error(fusion, held_out)
    history = fit_residual(fusion, learned_samples(fusion, train), steps=60, lr=2e-2, batch=2)
    assert len(history) == 60 and history[-1] < history[0]
    assert fusion_error(fusion, held_out) < 0.2 < 0.9 < before
    assert all(torch.equal(v, fusion.net.state_dict()[k]) for k, v in net.items())  # the network stays frozen


def test_fit_residual_needs_a_residual_and_samples():
    samples = learned_samples(LearnedFusion(fill=False), _biased_scenes(1, 0))
    with pytest.raises(ValueError, match="residual=True"):
        fit_residual(LearnedFusion(fill=False), samples)
    with pytest.raises(ValueError, match="at least one sample"):
        fit_residual(LearnedFusion(fill=False, residual=True), [])
