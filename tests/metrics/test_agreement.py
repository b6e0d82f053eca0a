import math

import pytest
import torch

from mestereo.metrics import agreement_rate, lr_consistent
from mestereo.metrics.agreement import sample_rows

NAN = math.nan


def as_map(values):
    return torch.tensor(values, dtype=torch.float32).view(1, 1, 1, -1)


def test_consistency_by_hand():
    # a right map of a plane at 2 px: right pixel x matches left x + 2
    right = as_map([2, 2, 2, 2, 2, 2])
    left = as_map([NAN, 0.5, 2, 3, 3.5, 2])
    # x=0 hole; x=1: lands at -1 (outside); x=2 -> 0: |2-2|; x=3 -> 0: 1 <= 1; x=4 -> 0.5: 1.5; x=5 -> 3
    assert lr_consistent(left, right)[0, 0, 0].tolist() == [False, False, True, True, False, True]
    assert lr_consistent(left, right, max_diff=1.5)[0, 0, 0, 4]


def test_right_view_is_interpolated_and_nan_aware():
    values = as_map([0, 10, NAN, 30])
    x = as_map([0.5, 1, 1.5, 3, 3.2, -0.1])
    out = sample_rows(values, x)[0, 0, 0].tolist()
    assert out[:2] == [5, 10] and math.isnan(out[2]) and out[3] == 30 and math.isnan(out[4]) and math.isnan(out[5])


def test_consistency_against_a_per_pixel_loop():
    torch.manual_seed(1)
    left = (4 * torch.rand(2, 1, 5, 12)).round(decimals=1)
    right = left + torch.randn_like(left)
    right[0, 0, 1, 3] = NAN
    got = lr_consistent(left, right)
    for b in range(2):
        for y in range(5):
            for x in range(12):
                t = x - left[b, 0, y, x].item()
                ok = 0 <= t <= 11
                if ok:
                    i = math.floor(t)
                    w = t - i
                    a = right[b, 0, y, i].item()
                    v = a if w == 0 else a + w * (right[b, 0, y, i + 1].item() - a)
                    ok = not math.isnan(v) and abs(left[b, 0, y, x].item() - v) <= 1
                assert got[b, 0, y, x].item() == ok, (b, y, x)


def test_agreement_by_hand():
    ref = as_map([10, 10, 10, 10, 10, NAN])
    pred = as_map([12, 12.5, NAN, 8, 99, 10])
    mask = as_map([1, 1, 1, 1, 0, 0]).bool()
    assert agreement_rate(pred, ref, mask).item() == pytest.approx(2 / 4)
    assert agreement_rate(pred, ref, mask, tolerance=3).item() == pytest.approx(3 / 4)
    assert agreement_rate(pred, ref, torch.zeros_like(mask)).isnan().all()
    with pytest.raises(ValueError, match="mask must be a bool"):
        agreement_rate(pred, ref, mask.float())
