"""torch.export, torch.compile and (where installed) ONNX export of the compact networks."""

import pytest
import torch
from hydra.utils import instantiate

from mestereo.config import compose


@pytest.fixture(scope="module")
def compact():
    torch.manual_seed(0)
    return instantiate(compose(["model=du2cnn_compact", "fusion=learnable"]).model).eval()


@pytest.fixture(scope="module")
def stack():
    return torch.rand(1, 3, 2, 3, 45, 70, generator=torch.Generator().manual_seed(3))


def _eager(model, x):
    """Eager output on the route torch.export traces (autograd on: the parameters need gradients). Under
    no_grad the correlation and BatchNorm take inference routes equal within float rounding, not bit for bit
    (tests/models/test_inference.py checks those)."""
    with torch.enable_grad():
        return model(x).detach()


def test_torch_export_du2cnn_matches_eager(compact, stack):
    pair = stack[:, 0]
    program = torch.export.export(compact.du2cnn, (pair,))
    with torch.no_grad():
        torch.testing.assert_close(program.module()(pair), _eager(compact.du2cnn, pair))


def test_torch_export_mestereo_du2cnn_matches_eager(compact, stack):
    program = torch.export.export(compact, (stack,))
    with torch.no_grad():
        torch.testing.assert_close(program.module()(stack), _eager(compact, stack))


def test_torch_compile_full_graph_matches_eager(compact, stack):
    # aot_eager traces the whole model with Dynamo and AOTAutograd (no graph break allowed) without
    # spending the test's time on code generation.
    pair = stack[:, 0]
    compiled = torch.compile(compact.du2cnn, backend="aot_eager", fullgraph=True)
    with torch.no_grad():
        torch.testing.assert_close(compiled(pair), compact.du2cnn(pair))


def test_onnx_export(compact, stack, tmp_path):
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("onnxscript")
    pair = stack[:, 0]
    path = tmp_path / "du2cnn.onnx"
    torch.onnx.export(compact.du2cnn, (pair,), str(path), dynamo=True)
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    ort = pytest.importorskip("onnxruntime")
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (out,) = session.run(None, {session.get_inputs()[0].name: pair.numpy()})
    with torch.no_grad():
        torch.testing.assert_close(torch.from_numpy(out), compact.du2cnn(pair), rtol=1e-4, atol=1e-3)
