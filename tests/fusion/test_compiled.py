import copy
import os

import pytest
import torch

from mestereo import DisparityFusion, ExposureFusion, LearnedFusion
from mestereo.fusion.compiled import CompiledFusion, compile_available, compiled

CONFIDENT = dict(
    contrast=0.0374, exposure=1.2273, consistency=0.4927, snr=0.3689, confidence=3.9671, sigma=0.163, tau=2.0296,
    window=7, levels=1, median_kernel=3, method="median",
)

pytestmark = pytest.mark.skipif(not hasattr(torch, "compile"), reason="torch.compile is not available")


class CountingBackend:
    """A ``torch.compile`` backend that runs the traced graph as it is and counts the compilations."""

    def __init__(self):
        self.graphs = 0

    def __call__(self, gm, example_inputs):
        self.graphs += 1
        return gm.forward


def _stack(n=3, h=12, w=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    d = 5 + 3 * torch.rand(1, n, 1, h, w, generator=g)
    dr = d + 0.3 * torch.randn(d.shape, generator=g)
    images = torch.rand(1, n, 3, h, w, generator=g)
    return d, images, dr


@pytest.mark.slow
def test_traced_confident_fusion_equals_eager_and_is_cached_per_shape():
    # tracing (no compiler: the graph runs as traced) takes ~10 s on a small CPU
    torch._dynamo.reset()
    fusion = DisparityFusion(**CONFIDENT)
    backend = CountingBackend()
    fast = CompiledFusion(fusion, backend=backend)
    d, images, dr = _stack()
    other = _stack(seed=1)
    with torch.inference_mode():
        out = fast(d, images, dr)
        ref = fusion(d, images, dr)
        graphs = backend.graphs
        assert graphs >= 1
        torch.testing.assert_close(fast(*other), fusion(*other), rtol=1e-5, atol=1e-4)
        assert backend.graphs == graphs  # the same shapes: the cached graphs
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-4)


@pytest.mark.slow
def test_traced_exposure_fusion_equals_eager_and_a_new_shape_compiles():
    torch._dynamo.reset()
    fusion = ExposureFusion(levels=1)  # a small graph: tracing costs seconds per node on a small CPU
    backend = CountingBackend()
    fast = CompiledFusion(fusion, backend=backend)
    images = torch.rand(1, 3, 3, 12, 17, generator=torch.Generator().manual_seed(1))
    with torch.inference_mode():
        torch.testing.assert_close(fast(images), fusion(images), rtol=0, atol=1e-6)
        graphs = backend.graphs
        fast(torch.rand(1, 3, 3, 10, 11))  # static shapes: a graph of its own
        assert backend.graphs > graphs


def test_gradients_run_the_eager_reference():
    backend = CountingBackend()
    fusion = DisparityFusion(learnable=True)
    d, images, _ = _stack(n=2)
    out = CompiledFusion(fusion, backend=backend)(d, images)
    out.sum().backward()
    assert backend.graphs == 0 and fusion.contrast.raw.grad is not None


def test_a_failing_compiler_falls_back_to_eager_with_one_warning():
    def broken(gm, example_inputs):
        raise RuntimeError("no compiler here")

    torch._dynamo.reset()
    fusion = ExposureFusion()
    fast = CompiledFusion(fusion, backend=broken)
    images = torch.rand(1, 2, 3, 8, 8)
    fusion.levels = 2
    with torch.inference_mode(), pytest.warns(UserWarning, match="running eagerly"):
        out = fast(images)
    torch.testing.assert_close(out, fusion(images), rtol=0, atol=0)
    with pytest.raises(Exception, match="no compiler here"):
        with torch.inference_mode():
            CompiledFusion(fusion, backend=broken, fallback=False)(torch.rand(1, 2, 3, 9, 9))


def test_input_errors_are_the_eager_ones_and_the_wrapper_is_cached():
    fusion = DisparityFusion()
    fast = compiled(fusion, backend="eager")
    assert compiled(fusion, backend="eager") is fast
    assert list(fusion.state_dict()) == list(DisparityFusion().state_dict())  # the module is left as it is
    copy.deepcopy(fusion)
    with pytest.raises(TypeError, match="fusion"):
        CompiledFusion("not a module")


@pytest.mark.slow
@pytest.mark.skipif(
    os.environ.get("MESTEREO_COMPILE_TESTS") != "1" or not compile_available(),
    reason="Inductor compiles for minutes on a small CPU: set MESTEREO_COMPILE_TESTS=1 (needs a C++ compiler)",
)
def test_inductor_equals_eager_on_a_small_input():
    torch._dynamo.reset()
    fusion = DisparityFusion(**CONFIDENT)
    d, images, dr = _stack()
    with torch.inference_mode():
        out = CompiledFusion(fusion, fallback=False)(d, images, dr)
        torch.testing.assert_close(out, fusion(d, images, dr), rtol=1e-5, atol=1e-4)
        stack = torch.rand(1, 3, 3, 12, 17)
        mertens = ExposureFusion()
        torch.testing.assert_close(CompiledFusion(mertens, fallback=False)(stack), mertens(stack), rtol=0, atol=1e-5)
        # the learned fusion on maps with holes: its masks once broke Inductor's C++ (a byte view of a bool mask),
        # and its fill (here of the pixel no exposure matched) its symbolic shapes: the fill runs eagerly
        learned = LearnedFusion(weights="learned_fusion_sgbm", method="mean")
        d[..., 2:5, 3:7] = float("nan")
        d[..., 0, 0] = float("nan")
        dr[..., 6:8, :4] = float("nan")
        torch.testing.assert_close(CompiledFusion(learned, fallback=False)(d, images, dr), learned(d, images, dr),
                                   rtol=1e-4, atol=1e-3)
