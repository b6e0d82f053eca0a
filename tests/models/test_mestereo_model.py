"""MEStereoDu2CNN: the stereo-fusion pipeline with the learned backend, built by hand and by Hydra."""

import pytest
import torch
from hydra.utils import instantiate
from torch import nn

from mestereo.config import compose
from mestereo.fusion.disparity_fusion import DisparityFusion
from mestereo.geometry.depth import DisparityToDepth
from mestereo.models import Du2CNN, MEStereoDu2CNN, MonoDepthClues
from mestereo.pipeline import StereoFusionPipeline


@pytest.fixture
def model(make_du2cnn):
    return MEStereoDu2CNN(make_du2cnn(), DisparityFusion(learnable=True))


def test_is_the_pipeline_with_the_learned_backend(model):
    assert isinstance(model, StereoFusionPipeline)
    assert model.backend is model.du2cnn and isinstance(model.du2cnn, Du2CNN)


def test_odd_size_stack_gives_a_finite_non_negative_fused_map(model):
    model.eval()
    with torch.no_grad():
        out = model(torch.rand(1, 3, 2, 3, 123, 187))
    assert out.shape == (1, 1, 123, 187)
    assert torch.isfinite(out).all() and (out >= 0).all()


def test_exposures_run_as_one_batch_through_du2cnn(model):
    model.eval()
    stack = torch.rand(2, 3, 2, 3, 40, 56)
    with torch.no_grad():
        result = model(stack, return_intermediates=True)
        one_by_one = torch.stack([model.du2cnn(stack[:, k]) for k in range(3)], dim=1)
        torch.testing.assert_close(result["disparities"], one_by_one, rtol=1e-4, atol=1e-4)
        torch.testing.assert_close(result["disparity"], model.fusion(result["disparities"], stack[:, :, 0]))
    assert result["disparities"].shape == (2, 3, 1, 40, 56)
    assert result["weights"].shape == (2, 3, 1, 40, 56)
    torch.testing.assert_close(result["weights"].sum(1), torch.ones(2, 1, 40, 56))


def test_training_reaches_every_stage_and_the_learnable_fusion(model):
    model.train()
    model(torch.rand(1, 3, 2, 3, 64, 64)).mean().backward()
    net = model.du2cnn
    for part in (net.encoder.left, net.encoder.right, net.decoder, net.mono, model.fusion):
        grads = [p.grad for p in part.parameters()]
        assert grads and any(g is not None and g.abs().sum() > 0 for g in grads), type(part).__name__
    for name, p in model.fusion.named_parameters():
        assert p.grad is not None and p.grad.abs() > 0, name


def test_sequential_with_disparity_to_depth(model):
    model.eval()
    to_depth = DisparityToDepth(baseline=0.2, focal=500.0, doffs=0.0)
    stack = torch.rand(1, 3, 2, 3, 33, 45)
    with torch.no_grad():
        depth = nn.Sequential(model, to_depth)(stack)
        torch.testing.assert_close(depth, 0.2 * 500.0 / model(stack))
    assert depth.shape == (1, 1, 33, 45)


def test_du2cnn_arguments_or_module_but_not_both(make_du2cnn):
    built = MEStereoDu2CNN(
        mono=MonoDepthClues("resnet18", width=8, features=8, head_channels=4),
        encoder={"stem_channels": 8, "widths": [8, 16], "depths": [1, 1], "kernels": [3, 3], "strides": [2, 2],
                 "expansions": [1, 2]},
        decoder={"channels": 16},
    )
    assert isinstance(built.fusion, DisparityFusion)
    assert built.du2cnn.encoder.out_channels == (8, 8, 16)
    with pytest.raises(TypeError, match="not both"):
        MEStereoDu2CNN(make_du2cnn(), encoder_input="rgb")


def test_bad_stack_raises(model):
    with pytest.raises(ValueError, match=r"stack must have shape"):
        model(torch.rand(1, 2, 3, 32, 32))
    with pytest.raises(ValueError, match=r"\[0.0, 1.0\]"):
        model(torch.rand(1, 3, 2, 3, 32, 32) + 2)


def test_hydra_compact_config_with_learnable_fusion():
    cfg = compose(["model=du2cnn_compact", "fusion=learnable"])
    model = instantiate(cfg.model)
    assert type(model) is MEStereoDu2CNN
    assert isinstance(model.fusion, DisparityFusion)
    assert [n for n, _ in model.fusion.named_parameters()] == ["contrast.raw", "exposure.raw", "sigma.raw"]
    net = model.du2cnn
    assert net.mono.variant == "resnet18" and not net.mono.frozen and not net.encoder.shared_weights
    assert net.encoder_input == "rgb_clues" and net.disparity_scale == 1.0
    assert sorted(net.encoder.correlations) == ["1", "2"] and net.cost_level == 1
    assert tuple(cfg.model.du2cnn.encoder.widths)[-1] == net.encoder.out_channels[-1]


def test_hydra_overrides_reach_every_architectural_choice():
    cfg = compose([
        "model=du2cnn_compact",
        "model.du2cnn.encoder.shared_weights=true",
        "model.du2cnn.encoder_input=clues",
        "model.du2cnn.encoder.correlation_levels=[]",
        "model.du2cnn.cost_head=null",
        "model.du2cnn.disparity_scale=null",
        "model.du2cnn.mono.variant=resnet34",
        "model.du2cnn.mono.freeze=true",
        "model.du2cnn.encoder.widths=[8,16,16,24,32]",
        "model.du2cnn.decoder.channels=64",
    ])
    net = instantiate(cfg.model).du2cnn
    assert net.encoder.left is net.encoder.right
    assert net.encoder.left.stem[0].in_channels == 1 and not net.encoder.correlations and net.cost_head is None
    assert net.disparity_scale is None
    assert len(net.mono.pretrained.layer3) == 6 and net.mono.frozen  # ResNet-34: 6 blocks in stage 3
    assert net.encoder.out_channels == (8, 16, 16, 24, 32)
    assert net.decoder.entry[0].out_channels == 64


def test_hydra_paper_config_is_midas_v21_and_b0():
    cfg = compose(["model=du2cnn_paper"])
    with torch.device("meta"):  # the ResNeXt-101 clues: build the shapes only
        model = instantiate(cfg.model)
    net = model.du2cnn
    # the paper's choices: clues only, the product only, disparities relative to the width
    assert net.encoder_input == "clues" and not net.encoder.correlations and net.disparity_scale is None
    assert net.cost_head is None
    assert net.mono.variant == "midas_v21" and net.mono.frozen
    assert net.encoder.out_channels == (16, 24, 40, 112, 320)
    assert sum(p.numel() for p in net.encoder.left.parameters()) == 3_595_388 - 3 * 32 * 9 + 32 * 9  # 1-channel stem
