"""exp_floored: torch.exp within e * finfo.tiny everywhere, exactly torch.exp above its floor. lower_median:
torch.nanmedian over the stacked maps, value for value."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.numerics import exp_floored, lower_median


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_exp_floored_is_exp_within_e_tiny(dtype):
    tiny = torch.finfo(dtype).tiny
    floor = math.log(tiny) + 1.0
    x = torch.cat([torch.linspace(-1500, 20, 20001, dtype=dtype),
                   torch.tensor([-float("inf"), floor, floor - 1e-3, 0.0], dtype=dtype)])
    got, want = exp_floored(x), torch.exp(x)
    bottom = torch.exp(torch.tensor(floor, dtype=dtype))  # e * tiny, as rounded
    assert bottom.item() == pytest.approx(math.e * tiny, rel=1e-6)
    assert (got - want).abs().max() <= bottom
    above = x > floor
    assert torch.equal(got[above], want[above])  # bit for bit where the argument is above the floor
    assert (got[~above] == bottom).all()
    assert exp_floored(torch.tensor([float("nan")], dtype=dtype)).isnan().all()


def test_exp_floored_gradient_is_exps_above_the_floor_and_zero_below():
    x = torch.tensor([-2.0, 0.5, -1000.0], dtype=torch.float64, requires_grad=True)
    exp_floored(x).sum().backward()
    assert torch.allclose(x.grad[:2], torch.exp(x.detach()[:2])) and x.grad[2] == 0
    assert torch.autograd.gradcheck(exp_floored, (torch.randn(6, dtype=torch.float64, requires_grad=True),))


def test_exp_floored_refuses_what_is_not_a_float_tensor():
    with pytest.raises(TypeError, match="floating-point"):
        exp_floored(torch.tensor([1, 2]))
    with pytest.raises(TypeError, match="torch.Tensor"):
        exp_floored([1.0])


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 8), size=st.integers(1, 40), seed=st.integers(0, 10_000), holes=st.floats(0.0, 1.0),
       ties=st.booleans())
def test_lower_median_is_nanmedian_of_the_stack(n, size, seed, holes, ties):
    g = torch.Generator().manual_seed(seed)
    values = torch.randn(n, size, generator=g, dtype=torch.float64)
    if ties:  # few distinct values: equal keys must not change the pick
        values = values.round()
    values[torch.rand(n, size, generator=g) < holes] = float("nan")
    got = lower_median(list(values.unbind(0)))
    want = values.nanmedian(0).values  # the lower of the two middle values for an even count
    assert torch.equal(got.isnan(), want.isnan())
    assert torch.equal(got.nan_to_num(0.0), want.nan_to_num(0.0))


def test_lower_median_hand_values_and_infinities_count_as_missing():
    nan, inf = float("nan"), float("inf")
    rows = [[4.0, 1.0, 3.0, 2.0], [nan, 5.0, nan, 1.0], [inf, -inf, 7.0, nan], [nan, nan, nan, nan]]
    got = lower_median([torch.tensor(r) for r in zip(*rows, strict=True)])  # one tensor per column
    assert got[:3].tolist() == [2.0, 1.0, 7.0] and got[3].isnan()
    x = torch.rand(2, 3)
    assert torch.equal(lower_median([x]), x)


def test_lower_median_keeps_the_gradient_of_the_value_it_picks():
    values = [torch.tensor([3.0, 1.0], dtype=torch.float64, requires_grad=True) for _ in range(3)]
    with torch.no_grad():
        values[1][0] = 5.0
        values[2][1] = 2.0
    lower_median(values).sum().backward()
    # column 0: 3, 5, 3 -> a 3 (one of the first and third); column 1: 1, 1, 2 -> a 1
    assert values[1].grad[0] == 0 and values[2].grad[1] == 0
    assert sum(v.grad[0] for v in values) == 1 and sum(v.grad[1] for v in values) == 1


def test_lower_median_refuses_bad_values():
    with pytest.raises(TypeError, match="non-empty sequence"):
        lower_median([])
    with pytest.raises(TypeError, match="non-empty sequence"):
        lower_median(torch.rand(3, 4))
    with pytest.raises(TypeError, match="floating-point"):
        lower_median([torch.tensor([1, 2])])
    with pytest.raises(TypeError, match="floating-point"):
        lower_median([[1.0, 2.0]])
    with pytest.raises(ValueError, match="one shape and dtype"):
        lower_median([torch.rand(2), torch.rand(3)])
