"""The shipped weights: they load into the architecture recorded with them, and the fused disparity of
the pretrained pipeline on the Motorcycle sample (downscaled to half size for speed) is finite and
within the bound stated in the README."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from mestereo import MEStereoDu2CNN
from mestereo.models.pretrained import (
    DEFAULT_WEIGHTS,
    pretrained_du2cnn,
    read_info,
)
from mestereo.models.scaled import ScaledStereo

# EPE (px, on the half-size sample, simulated EV -2/0/+2 exposures) the shipped model must stay below:
# measured 2.03 px when the weights were shipped (see the README's training section).
EPE_BOUND = 3.0


def half_size_sample() -> tuple[torch.Tensor, torch.Tensor]:
    from mestereo.data.sample import sample_motorcycle

    item = sample_motorcycle()
    stack = item["stereo"]  # (N, 2, 3, 500, 741)
    n, v, c, h, w = stack.shape
    size = (h // 2, w // 2)
    small = F.interpolate(stack.flatten(0, 1), size=size, mode="area").unflatten(0, (n, v)).clamp(0, 1)
    gt = F.interpolate(item["disparity"][None], size=size, mode="nearest")[0] * (size[1] / w)
    return small, gt


def test_shipped_weights_are_small_and_documented():
    assert DEFAULT_WEIGHTS.is_file() and DEFAULT_WEIGHTS.stat().st_size < 20 * 2**20
    info = read_info()
    assert info["command"].startswith("mestereo train ") and info["trained_steps"] > 0
    assert info["du2cnn"]["disparity_scale"] == 1.0  # disparities in pixels, whatever the width


def test_the_documented_command_composes_the_shipped_architecture():
    """`mestereo train experiment=du2cnn_compact_shipped` builds exactly the network in the shipped JSON,
    and so does model=du2cnn_compact (the shipped network is that config)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    from mestereo.config import compose, config_dir

    info = read_info()
    with initialize_config_dir(str(config_dir()), version_base=None):
        cfg = hydra_compose("train_app", info["command"].split()[2:])
    assert OmegaConf.to_container(cfg.model.du2cnn, resolve=True) == info["du2cnn"]
    assert OmegaConf.to_container(compose(["model=du2cnn_compact"]).model.du2cnn, resolve=True) == info["du2cnn"]


def test_shipped_weights_load_strictly():
    net = pretrained_du2cnn()
    assert not net.training and not isinstance(net, ScaledStereo)  # pixels: runs on the input as it is
    assert torch.isfinite(net(torch.rand(1, 2, 3, 40, 56))).all()
    half = pretrained_du2cnn(scale=0.5)
    assert isinstance(half, ScaledStereo) and half.scale == 0.5
    assert pretrained_du2cnn(scale=0.5, width=100).width == 100  # a width wins over a scale


def test_fused_disparity_on_the_sample_is_finite_and_within_the_bound():
    from mestereo.metrics import depth_metrics

    stack, gt = half_size_sample()
    model = MEStereoDu2CNN.pretrained()
    with torch.inference_mode():
        fused = model(stack[None])
    assert fused.shape == (1, 1, *stack.shape[-2:]) and torch.isfinite(fused).all()
    epe = float(depth_metrics(fused, gt[None])["epe"][0])
    assert epe < EPE_BOUND, epe


def test_weights_that_do_not_fit_are_refused(tmp_path):
    import json

    from safetensors.torch import load_file, save_file

    tensors = load_file(str(DEFAULT_WEIGHTS))
    name = next(k for k in tensors if k.endswith("weight") and tensors[k].ndim == 4)
    tensors[name] = tensors[name][:, :1].contiguous()
    bad = tmp_path / "bad.safetensors"
    save_file(tensors, str(bad))
    (tmp_path / "bad.json").write_text(json.dumps(read_info()))
    with pytest.raises(ValueError, match="shape mismatches"):
        pretrained_du2cnn(bad)
    with pytest.raises(FileNotFoundError, match="config of the weights is missing"):
        save_file(tensors, str(tmp_path / "lonely.safetensors"))
        pretrained_du2cnn(tmp_path / "lonely.safetensors")


def test_classmethod_loads_the_shipped_weights():
    from mestereo import MEStereoDu2CNN

    a, net = MEStereoDu2CNN.pretrained(), pretrained_du2cnn()
    assert isinstance(a, MEStereoDu2CNN) and not a.training
    for (na, ta), (nb, tb) in zip(a.du2cnn.state_dict().items(), net.state_dict().items(), strict=True):
        assert na == nb and torch.equal(ta, tb)


def test_a_width_relative_network_runs_at_its_training_width(tmp_path):
    """Weights whose disparities are fractions of the width (the paper's form) run at their crops' width."""
    import json

    from hydra.utils import instantiate
    from safetensors.torch import save_file

    config = {
        "_target_": "mestereo.models.du2cnn.Du2CNN", "_convert_": "all", "encoder_input": "rgb",
        "encoder": {"stem_channels": 8, "widths": [8, 8, 8, 8, 8], "depths": [1] * 5, "kernels": [3] * 5,
                    "strides": [1, 2, 2, 2, 2], "expansions": [1] * 5},
        "decoder": {"channels": 16}, "mono": {"checkpoint": None},
    }
    net = instantiate({k: v for k, v in config.items() if k != "mono"})
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(tmp_path / "w.safetensors"))
    (tmp_path / "w.json").write_text(json.dumps({"du2cnn": config, "train": {"augment": {"crop": [32, 48]}}}))
    loaded = pretrained_du2cnn(tmp_path / "w.safetensors")
    assert isinstance(loaded, ScaledStereo) and loaded.width == 48
    assert loaded(torch.rand(1, 2, 3, 40, 96)).shape == (1, 1, 40, 96)


def test_hints_need_a_network_trained_with_guidance():
    with pytest.raises(ValueError, match="trained without guidance"):
        pretrained_du2cnn(hints=True)
    with pytest.raises(ValueError, match="trust_hints=3.0: the network of .* was trained without guidance"):
        pretrained_du2cnn(trust_hints=3.0)
    with pytest.raises(ValueError, match="holes=cap: the network of .* was trained without guidance"):
        pretrained_du2cnn(holes="cap")
    with pytest.raises(ValueError, match="no matching head"):
        pretrained_du2cnn(max_disparity=200)
