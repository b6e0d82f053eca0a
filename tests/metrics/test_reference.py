import math

import pytest
import torch

from mestereo.metrics import help_harm

NAN = math.nan


def as_map(values):
    return torch.tensor(values, dtype=torch.float32).view(1, 1, 1, -1)


def test_help_harm_by_hand():
    #          ref wrong/ours right, ref right/ours wrong, both right, both wrong, ref right/ours hole,
    #          ref hole/ours right, ref hole/ours wrong, unknown gt
    gt = as_map([10, 10, 10, 10, 10, 10, 10, NAN])
    ref = as_map([15, 11, 10, 20, 10, NAN, NAN, 10])
    pred = as_map([12, 14, 9, 4, NAN, 10, 30, 50])
    m = help_harm(pred, ref, gt)
    # the reference has a value on 5 known pixels: 1 helped, 2 harmed (one off, one hole)
    assert m["help_rate"].item() == pytest.approx(1 / 5)
    assert m["harm_rate"].item() == pytest.approx(2 / 5)
    assert m["bad3_reference_holes"].item() == pytest.approx(1 / 2)


def test_help_minus_harm_is_the_difference_of_bad3():
    gt = 10 + 20 * torch.rand(2, 1, 16, 16)
    ref = gt + 6 * torch.randn_like(gt)
    pred = gt + 6 * torch.randn_like(gt)
    m = help_harm(pred, ref, gt)
    bad = lambda x: ((x - gt).abs() > 3).float().mean((1, 2, 3))  # noqa: E731
    torch.testing.assert_close(m["help_rate"] - m["harm_rate"], bad(ref) - bad(pred))
    assert m["bad3_reference_holes"].isnan().all()  # no holes


def test_the_same_map_neither_helps_nor_harms():
    gt = as_map([10, 20, 30, 40])
    ref = as_map([10, 27, NAN, 40])
    m = help_harm(ref.clone(), ref, gt)
    assert m["help_rate"] == 0 and m["harm_rate"] == 0 and m["bad3_reference_holes"] == 1


def test_exceptions():
    with pytest.raises(ValueError, match="reference must have shape"):
        help_harm(as_map([1.0]), torch.ones(1, 1), as_map([1.0]))
    with pytest.raises(ValueError, match="same shape"):
        help_harm(as_map([1.0]), as_map([1.0, 2.0]), as_map([1.0]))
