import math

import kornia
import pytest
import torch

from mestereo.metrics import bad_pixel_rate, depth_edges, depth_metrics, edge_band, edge_band_metrics

NAN = math.nan


def step(h=20, w=30, at=15, low=10.0, high=20.0):
    gt = torch.full((1, 1, h, w), low)
    gt[..., at:] = high
    return gt


def columns(mask):
    """The columns where every row of the mask is True, and check that rows agree."""
    m = mask[0, 0]
    assert (m == m[:1]).all()
    return torch.nonzero(m[0]).flatten().tolist()


def test_step_edge_band_is_exactly_where_it_must_be():
    gt = step()
    assert columns(depth_edges(gt)) == [14, 15]  # both sides of the jump
    assert columns(edge_band(gt)) == list(range(14 - 5, 15 + 5 + 1))
    assert columns(edge_band(gt, radius=0)) == [14, 15]
    assert columns(edge_band(gt, radius=2)) == list(range(12, 18))


def test_horizontal_edge_and_threshold():
    gt = step().transpose(-1, -2).contiguous()  # a jump between rows 14 and 15
    band = edge_band(gt)[0, 0]
    assert torch.equal(torch.nonzero(band.all(dim=1)).flatten(), torch.arange(9, 21))
    assert not band[:9].any() and not band[21:].any()
    ramp = torch.arange(1.0, 31.0).expand(1, 1, 20, 30).contiguous()  # 1 px per column: not > 1
    assert not depth_edges(ramp).any() and depth_edges(ramp * 1.01).all()
    assert not depth_edges(step(high=10.9)).any() and depth_edges(step(high=11.1)).any()


def test_unknown_ground_truth_makes_no_edge():
    gt = torch.full((1, 1, 10, 10), 5.0)
    gt[..., :, 5:] = NAN  # known next to unknown: no jump
    gt[..., 0, 0] = math.inf
    gt[..., 9, 0] = 0.0  # <= 0 is unknown too
    assert not depth_edges(gt).any()


def test_band_equals_kornia_dilation():
    gt = 10 + 10 * (torch.rand(2, 1, 24, 32) > 0.9).float()
    kernel = torch.ones(11, 11)
    dilated = kornia.morphology.dilation(depth_edges(gt).float(), kernel, border_type="constant", border_value=0.0)
    assert torch.equal(edge_band(gt), dilated > 0)


def test_bad3_inside_and_outside_the_band_by_hand():
    gt = step()
    pred = gt.clone()
    pred[..., :, 12] = 14.5  # 4.5 px off inside the band
    pred[..., :5, 25] = NAN  # holes outside the band count as bad
    pred[..., :, 2] = 12.0  # 2 px off: not bad
    m = edge_band_metrics(pred, gt)
    assert m["bad3_edge"].item() == pytest.approx(20 / (20 * 12))
    assert m["bad3_rest"].item() == pytest.approx(5 / (20 * 18))
    everything = bad_pixel_rate(pred, gt)
    assert everything.item() == pytest.approx(25 / 600)
    torch.testing.assert_close(everything, depth_metrics(pred, gt)["bad3"])


def test_no_edge_gives_nan_inside_and_batches_separately():
    gt = torch.cat([torch.full((1, 1, 20, 30), 10.0), step()])
    m = edge_band_metrics(gt.clone(), gt)
    assert math.isnan(m["bad3_edge"][0]) and m["bad3_edge"][1] == 0 and (m["bad3_rest"] == 0).all()


def test_exceptions():
    with pytest.raises(ValueError, match="radius must be >= 0"):
        edge_band(step(), radius=-1)
    with pytest.raises(ValueError, match="gt must have shape"):
        edge_band(torch.ones(20, 30))
    with pytest.raises(ValueError, match="same shape"):
        edge_band_metrics(torch.ones(1, 1, 4, 4), torch.ones(1, 1, 4, 5))
    with pytest.raises(ValueError, match="valid must be a bool"):
        bad_pixel_rate(torch.ones(1, 1, 4, 4), torch.ones(1, 1, 4, 4), valid=torch.ones(1, 1, 4, 4))
