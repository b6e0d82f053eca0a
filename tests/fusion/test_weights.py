import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo import combine_weights
from mestereo.fusion.parameters import PositiveScalar


def test_combination_by_hand():
    c = torch.tensor([1.0, 3.0]).view(1, 2, 1, 1, 1)
    e = torch.tensor([0.5, 0.5]).view(1, 2, 1, 1, 1)
    w = combine_weights([c, e], [2.0, 1.0]).flatten()
    torch.testing.assert_close(w, torch.tensor([0.1, 0.9]))


def test_zero_exponent_switches_its_measure_off_exactly():
    a, b = torch.rand(2, 3, 1, 4, 4), torch.rand(2, 3, 1, 4, 4)
    torch.testing.assert_close(combine_weights([a, b], [1.0, 0.0]), combine_weights([a], [1.0]), rtol=0, atol=0)


@given(n=st.integers(1, 5), h=st.integers(1, 6), w=st.integers(1, 6), e=st.floats(0.0, 3.0))
@settings(max_examples=40, deadline=None)
def test_weights_sum_to_one_and_are_nonnegative(n, h, w, e):
    m = torch.rand(2, n, 1, h, w, dtype=torch.float64)
    m[m < 0.2] = 0.0
    valid = torch.rand(2, n, 1, h, w) > 0.3
    out = combine_weights([m, m.flip(1)], [e, 1.0], valid=valid)
    assert (out >= 0).all()
    torch.testing.assert_close(out.sum(1), torch.ones(2, 1, h, w, dtype=torch.float64))
    some = valid.any(1, keepdim=True).expand_as(valid)
    assert (out[some & ~valid] == 0).all()


def test_no_valid_exposure_gives_equal_weights():
    m = torch.rand(1, 4, 1, 2, 2)
    out = combine_weights([m], [1.0], valid=torch.zeros(1, 4, 1, 2, 2, dtype=torch.bool))
    torch.testing.assert_close(out, torch.full_like(m, 0.25))


def test_positive_scalar_fixed_and_learnable_agree():
    fixed, learn = PositiveScalar(0.3), PositiveScalar(0.3, learnable=True)
    assert fixed().item() == learn().detach().item()
    assert "raw" in dict(learn.named_parameters()) and "raw" in dict(fixed.named_buffers())
    off = PositiveScalar(0.0, learnable=True)
    assert off.is_off and off().item() == 0.0 and len(list(off.parameters())) == 0
    with pytest.raises(ValueError, match=">= 0"):
        PositiveScalar(-1.0)


def test_a_state_with_other_measures_off_is_refused_and_a_matching_one_loads():
    from mestereo import DisparityFusion, ExposureFusion

    # an exponent of 0 (off) and one of 1 were both stored as raw = 0: loading mixed them without a word
    assert torch.isneginf(PositiveScalar(0.0).raw) and PositiveScalar(1.0).raw.item() == 0.0
    with pytest.raises(RuntimeError, match="the state has contrast off, this module has it on"):
        DisparityFusion().load_state_dict(DisparityFusion(contrast=0.0).state_dict())
    with pytest.raises(RuntimeError, match="exposure.raw: the state has exposure on, this module has it off"):
        ExposureFusion(1.0, 1.0, 0.0).load_state_dict(ExposureFusion().state_dict())
    # the same measures on and off: the values load, and the loaded module computes what the source does
    source = DisparityFusion(contrast=0.0, exposure=2.0, learnable=True)
    target = DisparityFusion(contrast=0.0, learnable=True)
    target.load_state_dict(source.state_dict())
    d, images = 10 + torch.rand(1, 3, 1, 16, 20), torch.rand(1, 3, 3, 16, 20)
    torch.testing.assert_close(target(d, images), source(d, images), rtol=0, atol=0)


def test_mismatched_measures_are_rejected():
    with pytest.raises(ValueError, match="eps"):
        combine_weights([torch.rand(1, 2, 1, 3, 3)], [1.0], eps=0.0)
    with pytest.raises(ValueError, match="exponents"):
        combine_weights([torch.rand(1, 2, 1, 3, 3)], [1.0, 2.0])
    with pytest.raises(ValueError, match="measures\\[1\\]"):
        combine_weights([torch.rand(1, 2, 1, 3, 3), torch.rand(1, 3, 1, 3, 3)], [1.0, 1.0])


def test_inference_product_of_powers_equals_pow():
    # without autograd the product of powers is one exp of a sum of logs: the same up to float rounding,
    # and exactly 0 where a measure is 0
    g = torch.Generator().manual_seed(1)
    ms = [torch.rand(2, 3, 1, 6, 7, generator=g) for _ in range(4)]
    ms[1][..., 0, :] = 0.0
    es = [0.0374, 1.0, 3.9671, torch.tensor(0.3689)]
    with torch.no_grad():
        fast = combine_weights(ms, es)
    ref = torch.ones_like(ms[0])
    for m, e in zip(ms, es):
        ref = ref * m.double() ** float(e)
    ref = (ref + 1e-12) / (ref + 1e-12).sum(1, keepdim=True)
    torch.testing.assert_close(fast, ref.float(), rtol=2e-5, atol=1e-7)
    assert (fast[..., 0, :] == 1 / 3).all()  # a zero measure everywhere there: equal weights from eps alone


def test_tensor_exponent_one_is_the_plain_product_without_autograd():
    a, b = torch.rand(1, 3, 1, 4, 4), torch.rand(1, 3, 1, 4, 4)
    with torch.no_grad():
        assert torch.equal(combine_weights([a, b], [torch.tensor(1.0), 2.0]), combine_weights([a, b], [1.0, 2.0]))
