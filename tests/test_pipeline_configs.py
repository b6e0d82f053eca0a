"""instantiate(cfg.pipeline) gives the same kind of module whatever the backend and the fusion preset."""

import pytest
import torch
from hydra.utils import instantiate

from mestereo.config import compose
from mestereo.pipeline import StereoFusionPipeline


@pytest.mark.parametrize("backend", ["sgbm", "sgbm_wls", "sgbm_filled", "du2cnn", "du2cnn_guided"])
@pytest.mark.parametrize("fusion", ["fixed", "confident"])
def test_every_backend_and_fusion_make_a_stack_to_disparity_module(backend, fusion):
    pipe = instantiate(compose([f"backend={backend}", f"fusion={fusion}"]).pipeline)
    assert isinstance(pipe, StereoFusionPipeline)
    g = torch.Generator().manual_seed(0)
    scene = torch.rand(1, 3, 40, 80, generator=g)
    pair = torch.stack([scene[..., 8:72], scene[..., 4:68]], 1)  # the right view sees the scene 4 px to the right
    stack = torch.stack([pair * 0.5, pair, (pair * 1.5).clamp(max=1)], 1)
    with torch.no_grad():
        out = pipe(stack, return_intermediates=True)
    assert out["disparity"].shape == (1, 1, 40, 64) and out["disparities"].shape == (1, 3, 1, 40, 64)
    assert ("disparities_right" in out) == (fusion == "confident")
    valid = out["disparity"].isfinite()
    assert valid.any() and (out["disparity"][valid] >= 0).all()
    torch.testing.assert_close(out["weights"].sum(1), torch.ones(1, 1, 40, 64))
