"""DualEncoder: separate left/right weights (or one shared set) and the element-wise product at each resolution."""

import pytest
import torch

from mestereo.models import DualEncoder


def _params(module):
    return sum(p.numel() for p in module.parameters())


def test_features_are_the_product_of_the_two_encoders(tiny_encoder_kwargs):
    dual = DualEncoder(1, **tiny_encoder_kwargs).eval()
    left, right = torch.rand(2, 1, 64, 96), torch.rand(2, 1, 64, 96)
    with torch.no_grad():
        fused = dual(left, right)
        expected = [a * b for a, b in zip(dual.left(left), dual.right(right), strict=True)]
    assert len(fused) == 5
    for f, e in zip(fused, expected, strict=True):
        torch.testing.assert_close(f, e)
    assert [f.shape[-1] for f in fused] == [48, 24, 12, 6, 3]


def test_unshared_encoders_are_two_different_modules(tiny_encoder_kwargs):
    dual = DualEncoder(1, **tiny_encoder_kwargs)
    assert dual.left is not dual.right and len(dual.encoders) == 2
    assert _params(dual) == 2 * _params(dual.left)
    assert not torch.equal(dual.left.stem[0].weight, dual.right.stem[0].weight)
    # Order matters: swapping the views changes the result.
    dual.eval()
    left, right = torch.rand(1, 1, 64, 64), torch.rand(1, 1, 64, 64)
    with torch.no_grad():
        for a, b in zip(dual(left, right), dual(right, left), strict=True):
            assert not torch.allclose(a, b, rtol=1e-3, atol=0)


def test_shared_weights_are_one_module(tiny_encoder_kwargs):
    dual = DualEncoder(1, shared_weights=True, **tiny_encoder_kwargs).eval()
    assert dual.left is dual.right and len(dual.encoders) == 1
    assert _params(dual) == _params(DualEncoder(1, **tiny_encoder_kwargs).left)
    assert all(k.startswith("encoders.0.") for k in dual.state_dict())
    left, right = torch.rand(1, 1, 32, 32), torch.rand(1, 1, 32, 32)
    with torch.no_grad():  # one encoder and a commutative product: symmetric in the views
        for a, b in zip(dual(left, right), dual(right, left), strict=True):
            torch.testing.assert_close(a, b)
        for f, e in zip(dual(left, right), [x * y for x, y in zip(dual.left(left), dual.left(right), strict=True)],
                        strict=True):
            torch.testing.assert_close(f, e)


@pytest.mark.parametrize("shared_weights", [False, True])
def test_input_checks_name_the_view(tiny_encoder_kwargs, shared_weights):
    dual = DualEncoder(1, shared_weights=shared_weights, **tiny_encoder_kwargs).eval()
    view = torch.rand(2, 1, 32, 48)
    cases = [  # (left, right, error, message)
        (torch.rand(2, 3, 32, 48), view, ValueError, r"left must have shape \(B,C,H,W\) with C = 1, got shape \(2, 3"),
        (view, torch.rand(2, 3, 32, 48), ValueError, r"right must have shape \(B,C,H,W\) with C = 1"),
        (view, torch.rand(2, 1, 32, 32), ValueError,
         r"left \(2, 1, 32, 48\) and right \(2, 1, 32, 32\) differ in dimension 3"),
        # a batch of 1 would broadcast silently against the other view's batch
        (view, view[:1], ValueError, r"left \(2, 1, 32, 48\) and right \(1, 1, 32, 48\) differ in dimension 0"),
        (view.long(), view.long(), TypeError, "left must be a floating-point tensor, got dtype torch.int64"),
        (view, view.long(), TypeError, "right must be a floating-point tensor, got dtype torch.int64"),
        (view[0], view[0], ValueError, r"left must have shape \(B,C,H,W\), got 3-D shape \(1, 32, 48\)"),
        (view.numpy(), view, TypeError, "left must be a torch.Tensor, got ndarray"),
    ]
    with torch.no_grad():
        for left, right, error, message in cases:
            for call in (dual, dual.encode):
                with pytest.raises(error, match=message):
                    call(left, right)
