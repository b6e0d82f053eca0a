"""Kornia's test order over every stage pair (functional + module): smoke, cardinality, exception, gradcheck in
float64, module == functional, dynamo.

Each stage is one :class:`Stage` row; the six tests run over all rows. The stages' own test files check their
values against OpenCV, Kornia and hand-computed references; this harness checks the contract they share.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from math import ceil

import pytest
import torch
from helpers import as_tuple, assert_gradcheck, assert_same_outputs, shapes
from torch import nn

from mestereo.fusion.confidence import (
    LeftRightConsistency,
    SignalToNoise,
    ValidDensity,
    lr_consistency,
    signal_to_noise,
    valid_density,
)
from mestereo.fusion.disparity_fusion import DisparityFusion
from mestereo.fusion.exposure_fusion import ExposureFusion, exposure_fusion
from mestereo.fusion.measures import (
    ContrastWeight,
    Saturation,
    WellExposedness,
    contrast_weight,
    saturation,
    well_exposedness,
)
from mestereo.fusion.pyramid import (
    GaussianPyramid,
    LaplacianPyramid,
    PyramidBlend,
    gaussian_pyramid,
    laplacian_pyramid,
    pyramid_blend,
)
from mestereo.models.convex_upsample import ConvexUpsample, convex_upsample
from mestereo.models.correlation import Correlation1D, correlation_1d
from mestereo.models.lookup import lookup_cost

H, W, N = 9, 12, 3


def _rand(*shape, dtype=torch.float32, low=0.0, high=1.0):
    return low + (high - low) * torch.rand(*shape, dtype=dtype)


@dataclass
class Stage:
    """One stage: how to build it, its inputs for a batch size, the output shapes they give, and bad inputs."""

    name: str
    inputs: Callable[[int, torch.dtype], tuple[torch.Tensor, ...]]
    out_shapes: Callable[[int], list[tuple[int, ...]]]
    functional: Callable | None = None
    module: Callable[[], nn.Module] | None = None
    # (inputs for batch 2 -> bad inputs, exception type, words of the message)
    bad: list[tuple[Callable, type[Exception], str]] = field(default_factory=list)
    grad_wrt: tuple[int, ...] | None = (0,)  # None: not differentiable (no gradcheck)
    compile: bool = True  # cheap enough to trace with dynamo here


def _pyramid_shapes(b: int, c: int, levels: int) -> list[tuple[int, ...]]:
    out, h, w = [], H, W
    for _ in range(levels):
        out.append((b, c, h, w))
        h, w = ceil(h / 2), ceil(w / 2)  # OpenCV's pyrDown size
    return out


def _disparities(b, dtype):
    return (_rand(b, N, 1, H, W, dtype=dtype, low=2.0, high=6.0),)


def _images(b, dtype):
    return (_rand(b, N, 3, H, W, dtype=dtype, low=0.05, high=0.95),)


def _lr_pair(b, dtype):
    return _rand(b, N, 1, H, W, dtype=dtype, low=1.2, high=2.8), _rand(b, N, 1, H, W, dtype=dtype, low=1.2, high=2.8)


def _fusion_inputs(b, dtype):
    return _disparities(b, dtype) + _images(b, dtype)


def _blend_inputs(b, dtype):
    return _rand(b, N, 2, H, W, dtype=dtype), torch.softmax(_rand(b, N, 1, H, W, dtype=dtype), 1)


def _features(b, dtype):
    return _rand(b, 4, H, W, dtype=dtype, low=-1.0), _rand(b, 4, H, W, dtype=dtype, low=-1.0)


def _convex_inputs(b, dtype):
    return _rand(b, 1, 3, 4, dtype=dtype, high=5.0), _rand(b, 6, 3, 4, dtype=dtype, low=-1.0)


def _lookup_inputs(b, dtype):
    # disparities away from whole candidates, where the linear interpolation has no kink
    return _rand(b, 6, H, W, dtype=dtype), 1.0 + torch.randint(0, 3, (b, 1, H, W)).to(dtype) + _rand(
        b, 1, H, W, dtype=dtype, low=0.2, high=0.8)


def _nan_images(xs):
    (x,) = xs
    x = x.clone()
    x[0, 0, 0, 0, 0] = float("nan")
    return (x,)


def _swap_shapes(xs):
    return xs[0], xs[1][..., :-1]


STAGES = [
    Stage("contrast", _disparities, lambda b: [(b, N, 1, H, W)], lambda x: contrast_weight(x, 3),
          lambda: ContrastWeight(median_kernel=3), [(lambda xs: (xs[0][0, 0],), ValueError, "x must have shape")]),
    Stage("well_exposedness", _images, lambda b: [(b, N, 1, H, W)], lambda x: well_exposedness(x, 0.2),
          lambda: WellExposedness(sigma=0.2), [(lambda xs: (xs[0][:, :, :2],), ValueError, "3 channels")]),
    Stage("saturation", _images, lambda b: [(b, N, 1, H, W)], saturation, Saturation,
          [(lambda xs: (xs[0].to(torch.int64),), TypeError, "images")]),
    Stage("lr_consistency", _lr_pair, lambda b: [(b, N, 1, H, W)], lambda d, r: lr_consistency(d, r, 1.5),
          lambda: LeftRightConsistency(tau=1.5), [(_swap_shapes, ValueError, "disparity_right")], grad_wrt=(0, 1)),
    Stage("signal_to_noise", _images, lambda b: [(b, N, 1, H, W)], lambda x: signal_to_noise(x, 5),
          lambda: SignalToNoise(window=5), [(lambda xs: (xs[0][:, :, :1],), ValueError, "images must have shape")]),
    Stage("valid_density", _disparities, lambda b: [(b, N, 1, H, W)], lambda d: valid_density(d, 5),
          lambda: ValidDensity(5), [(lambda xs: (xs[0].expand(-1, -1, 2, -1, -1),), ValueError, "disparity")],
          grad_wrt=None),
    Stage("gaussian_pyramid", lambda b, dt: (_rand(b, 2, H, W, dtype=dt),), lambda b: _pyramid_shapes(b, 2, 3),
          lambda x: gaussian_pyramid(x, 3), lambda: GaussianPyramid(levels=3),
          [(lambda xs: (xs[0][0, 0],), ValueError, "shape")]),
    Stage("laplacian_pyramid", lambda b, dt: (_rand(b, 2, H, W, dtype=dt),), lambda b: _pyramid_shapes(b, 2, 3),
          lambda x: laplacian_pyramid(x, 3), lambda: LaplacianPyramid(levels=3),
          [(lambda xs: (xs[0][0, 0],), ValueError, "shape")]),
    Stage("pyramid_blend", _blend_inputs, lambda b: [(b, 2, H, W)], lambda i, w: pyramid_blend(i, w, 3),
          lambda: PyramidBlend(levels=3), [(lambda xs: (xs[0], xs[1][:, :-1]), ValueError, "weights")],
          grad_wrt=(0, 1)),
    Stage("exposure_fusion", _images, lambda b: [(b, 3, H, W)], lambda x: exposure_fusion(x, 1.0, 1.0, 1.0),
          lambda: ExposureFusion(contrast=1.0, saturation=1.0, exposure=1.0),
          [(_nan_images, ValueError, "images")], compile=False),
    # DisparityFusion has no functional form: the module alone (its weights are checked against the measures
    # in tests/fusion/test_disparity_fusion.py)
    Stage("disparity_fusion", _fusion_inputs, lambda b: [(b, 1, H, W)], None, lambda: DisparityFusion(levels=3),
          [(lambda xs: (xs[0][:, :2], xs[1]), ValueError, "disparities")], grad_wrt=(0, 1), compile=False),
    Stage("correlation_1d", _features, lambda b: [(b, 5, H, W)], lambda l, r: correlation_1d(l, r, 5),
          lambda: Correlation1D(5), [(_swap_shapes, ValueError, "one shape")], grad_wrt=(0, 1)),
    # a fresh ConvexUpsample's mask head outputs zeros: equal weights, the functional with a zero mask, x factor
    Stage("convex_upsample", _convex_inputs, lambda b: [(b, 1, 6, 8)],
          lambda d, f: convex_upsample(d, torch.zeros(d.shape[0], 36, 3, 4, dtype=d.dtype), 2) * 2,
          lambda: ConvexUpsample(6, 2, hidden=8), [(lambda xs: (xs[0][0], xs[1]), ValueError, "x")]),
    Stage("lookup_cost", _lookup_inputs, lambda b: [(b, 3, H, W)], lambda v, d: lookup_cost(v, d, 1), None,
          [(lambda xs: (xs[0], xs[1][:, :, :-1]), ValueError, "disparity")], grad_wrt=(0, 1)),
]
IDS = [s.name for s in STAGES]


def _runners(stage: Stage, dtype=torch.float32):
    """The callables of a stage: its functional and (built in ``dtype``) its module, where it has them."""
    out = []
    if stage.functional is not None:
        out.append(stage.functional)
    if stage.module is not None:
        out.append(stage.module().to(dtype))
    return out


@pytest.mark.parametrize("stage", STAGES, ids=IDS)
def test_smoke(stage):
    xs = stage.inputs(2, torch.float32)
    for run in _runners(stage):
        for y in as_tuple(run(*xs)):
            assert y.dtype == torch.float32 and y.isfinite().all()


@pytest.mark.parametrize("batch", [1, 3])
@pytest.mark.parametrize("stage", STAGES, ids=IDS)
def test_cardinality(stage, batch):
    xs = stage.inputs(batch, torch.float32)
    for run in _runners(stage):
        assert shapes(run(*xs)) == stage.out_shapes(batch)


@pytest.mark.parametrize("stage", STAGES, ids=IDS)
def test_exception(stage):
    assert stage.bad, "every stage names at least one bad input"
    xs = stage.inputs(2, torch.float32)
    for make_bad, error, words in stage.bad:
        for run in _runners(stage):
            with pytest.raises(error, match=words):
                run(*make_bad(xs))


@pytest.mark.parametrize("stage", [s for s in STAGES if s.grad_wrt is not None],
                         ids=[s.name for s in STAGES if s.grad_wrt is not None])
def test_gradcheck(stage):
    run = _runners(stage, torch.float64)[0]
    assert_gradcheck(run, stage.inputs(1, torch.float64), stage.grad_wrt)


@pytest.mark.parametrize("stage", [s for s in STAGES if s.functional and s.module],
                         ids=[s.name for s in STAGES if s.functional and s.module])
def test_module_equals_functional(stage):
    xs = stage.inputs(2, torch.float32)
    assert_same_outputs(stage.module()(*xs), stage.functional(*xs))


@pytest.mark.parametrize("stage", [s for s in STAGES if s.compile], ids=[s.name for s in STAGES if s.compile])
def test_dynamo(stage):
    # dynamo's tracing with the eager backend: the graph is captured without a (slow) inductor compile
    torch._dynamo.reset()
    xs = stage.inputs(2, torch.float32)
    run = _runners(stage)[-1]
    assert_same_outputs(torch.compile(run, backend="eager")(*xs), run(*xs))
