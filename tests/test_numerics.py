"""exp_floored: torch.exp within e * finfo.tiny everywhere, exactly torch.exp above its floor."""

import math

import pytest
import torch

from mestereo.numerics import exp_floored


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
