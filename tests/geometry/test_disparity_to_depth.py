import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torch import nn

from mestereo.geometry import DisparityToDepth, disparity_to_depth

NAN = float("nan")


def test_smoke_and_hand_values():
    d = torch.tensor([2.0, 10.0, 0.0, NAN, -31.0, -40.0]).view(1, 1, 1, -1)
    z = disparity_to_depth(d, baseline=0.5, focal=100.0, doffs=31.0)
    # 0.5 * 100 / (d + 31); d + 31 <= 0 has no depth
    expected = [50 / 33, 50 / 41, 50 / 31, NAN, NAN, NAN]
    torch.testing.assert_close(z, torch.tensor(expected).view(1, 1, 1, -1), equal_nan=True)
    assert disparity_to_depth(torch.tensor([[[[2.0]]]]), 0.5, 100.0).item() == pytest.approx(25.0)


def test_cardinality_dtype_and_per_sample_parameters():
    d = torch.full((3, 1, 4, 5), 8.0, dtype=torch.float64)
    baseline = torch.tensor([1.0, 2.0, 3.0])
    z = disparity_to_depth(d, baseline, focal=4.0, doffs=torch.tensor(0.0))
    assert z.shape == d.shape and z.dtype == torch.float64
    torch.testing.assert_close(z[:, 0, 0, 0], torch.tensor([0.5, 1.0, 1.5], dtype=torch.float64))


def test_exceptions():
    with pytest.raises(TypeError, match="disparity must be a floating-point"):
        disparity_to_depth(torch.ones(1, 1, 2, 2, dtype=torch.int32), 1.0, 1.0)
    with pytest.raises(TypeError, match="disparity must be a torch.Tensor"):
        disparity_to_depth([[1.0]], 1.0, 1.0)
    with pytest.raises(ValueError, match="baseline must be a scalar or have shape"):
        disparity_to_depth(torch.ones(2, 1, 2, 2), torch.ones(3), 1.0)
    with pytest.raises(TypeError, match="focal must be a number"):
        disparity_to_depth(torch.ones(1, 1, 2, 2), 1.0, "100")
    with pytest.raises(TypeError, match="doffs must be a number"):
        DisparityToDepth(1.0, 1.0, doffs=None)


def test_gradcheck():
    d = (torch.rand(2, 1, 3, 4, dtype=torch.float64) * 20 + 1).requires_grad_()
    b = torch.tensor([0.5, 2.0], dtype=torch.float64, requires_grad=True)
    f = torch.tensor(100.0, dtype=torch.float64, requires_grad=True)
    o = torch.tensor(3.0, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(disparity_to_depth, (d, b, f, o))


def test_gradient_is_finite_at_invalid_pixels():
    d = torch.tensor([[[[-5.0, 0.0, NAN, 4.0]]]], dtype=torch.float64, requires_grad=True)
    z = disparity_to_depth(d, 1.0, 10.0)
    z[torch.isfinite(z)].sum().backward()
    grad = d.grad[0, 0, 0]
    assert torch.equal(grad[:3], torch.zeros(3, dtype=torch.float64))
    assert grad[3].item() == pytest.approx(-10.0 / 16.0)


def test_module_matches_functional_and_composes():
    d = torch.rand(2, 1, 6, 7) * 30 + 1
    module = DisparityToDepth(baseline=193.001, focal=994.978, doffs=31.086)
    torch.testing.assert_close(module(d), disparity_to_depth(d, 193.001, 994.978, 31.086))
    model = nn.Sequential(nn.Identity(), module)
    torch.testing.assert_close(model(d), module(d))
    assert set(module.state_dict()) == {"baseline", "focal", "doffs"}
    assert list(module.parameters()) == []
    assert module.double()(d.double()).dtype == torch.float64 and module.baseline.dtype == torch.float64


def test_module_from_numbers_is_exact_in_float64_and_unchanged_in_float32():
    d = torch.linspace(5, 60, 12, dtype=torch.float64).view(1, 1, 3, 4)
    exact = 193.001 * 994.978 / (d + 31.086)  # the formula with Python's float64 constants
    module = DisparityToDepth(baseline=193.001, focal=994.978, doffs=31.086)
    # float32 constants would be ~4e-8 off relatively (an error of ~3e-4 here); .double() cannot restore them
    torch.testing.assert_close(module(d), exact, rtol=1e-13, atol=0)
    torch.testing.assert_close(module.to(torch.float64)(d), exact, rtol=1e-13, atol=0)
    # float32 input: the constants rounded to float32, as the functional form rounds them
    d32 = d.float()
    assert torch.equal(module(d32), disparity_to_depth(d32, 193.001, 994.978, 31.086))
    # a state saved with float32 buffers still loads, and float32 input gives what it gave with it
    old = {k: torch.tensor(v, dtype=torch.float32) for k, v in (("baseline", 193.001), ("focal", 994.978),
                                                                 ("doffs", 31.086))}
    loaded = DisparityToDepth(1.0, 1.0)
    loaded.load_state_dict(old)
    assert torch.equal(loaded(d32), disparity_to_depth(d32, old["baseline"], old["focal"], old["doffs"]))
    assert torch.equal(loaded(d32), module(d32))


@settings(max_examples=30, deadline=None)
@given(
    d=st.floats(0.0, 500.0), baseline=st.floats(0.01, 1000.0), focal=st.floats(1.0, 5000.0),
    doffs=st.floats(0.0, 200.0),
)
def test_law_inverse(d, baseline, focal, doffs):
    if d + doffs <= 1e-3:
        return
    z = disparity_to_depth(torch.tensor([[[[d]]]], dtype=torch.float64), baseline, focal, doffs)
    back = baseline * focal / z.item() - doffs
    assert math.isclose(back, d, rel_tol=1e-9, abs_tol=1e-9)
