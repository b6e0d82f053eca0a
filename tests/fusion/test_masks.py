import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mestereo.fusion.masks import all_finite, all_true, any_over, finite

# values exactly representable in float32 (hypothesis refuses an element that the array's dtype changes): a large
# finite one and the smallest subnormal
SPECIAL = st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -0.0, float(np.float32(1e38)),
                           float(np.float32(-1e-45)), 3.0])


@settings(max_examples=60, deadline=None)
@given(arrays(np.float32, st.tuples(st.integers(0, 4), st.integers(0, 5)), elements=SPECIAL | st.floats(width=32)))
def test_finite_equals_isfinite(a):
    x = torch.from_numpy(a)
    assert torch.equal(finite(x), torch.isfinite(x))
    assert torch.equal(finite(x.double()), torch.isfinite(x.double()))
    if not torch.isfinite(x).all():
        assert not all_finite(x)
    elif torch.isfinite(x.sum()):  # an overflowing sum of finite values answers False (tested below)
        assert all_finite(x)


def test_finite_of_integers_and_halves():
    assert finite(torch.arange(3)).all()
    h = torch.tensor([1.0, float("nan"), float("inf")], dtype=torch.float16)
    assert finite(h).tolist() == [True, False, False]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 3), st.booleans())
def test_any_over_equals_any(seed, dim, keepdim):
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(2, 3, 1, 4, 5, generator=g) < 0.3
    assert torch.equal(any_over(mask, dim, keepdim), mask.any(dim, keepdim=keepdim))
    strided = mask[:, :, :, ::2, 1:]  # not contiguous
    assert torch.equal(any_over(strided, dim, keepdim), strided.any(dim, keepdim=keepdim))


def test_any_over_empty_and_wrong_dtype():
    empty = torch.zeros(2, 0, 3, dtype=torch.bool)
    assert torch.equal(any_over(empty, 1), empty.any(1))
    with pytest.raises(TypeError, match="bool"):
        any_over(torch.ones(3), 0)


def test_all_finite_is_false_for_meta_and_an_overflowing_sum():
    assert not all_finite(torch.ones(3, device="meta"))
    assert not all_finite(torch.tensor([float("nan"), 1.0]))
    assert not all_finite(torch.tensor([3e38, 3e38]))  # finite values whose sum overflows: the general path
    assert all_finite(torch.zeros(2, 2))


@settings(max_examples=40, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 3), st.integers(1, 5)), elements=st.booleans()))
def test_all_true_equals_all(m):
    mask = torch.from_numpy(m)
    assert all_true(mask) == bool(mask.all())
    assert all_true(mask[:, ::2]) == bool(mask[:, ::2].all())  # a strided view
    assert not all_true(torch.ones(0, dtype=torch.bool))  # empty: the general path
