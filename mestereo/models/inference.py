"""Inference transforms of a built network: BatchNorm folded into the convolutions, channels-last weights,
bfloat16 autocast. None changes the architecture or the trained weights it was built from; each gives the
plain model's output within float tolerance (bfloat16: see ``docs/speed_network.md`` for what it costs).
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from mestereo.models.mbconv import ConvBNAct, fold_conv_bn
from mestereo.models.resnet import BasicBlock, Bottleneck


def _fold_into(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> None:
    weight, bias = fold_conv_bn(conv, bn)
    trainable = conv.weight.requires_grad
    conv.weight = nn.Parameter(weight, requires_grad=trainable)
    conv.bias = nn.Parameter(bias, requires_grad=trainable)


def fold_batch_norms(model: nn.Module) -> nn.Module:
    """Fold every eval-mode BatchNorm that directly follows a convolution into it, in place; returns ``model``.

    Found in :class:`~mestereo.models.mbconv.ConvBNAct` (every EfficientNet block, the cost head),
    in any ``nn.Sequential`` where a ``Conv2d`` is followed by a ``BatchNorm2d`` (the ResNet stem and
    projections), and in the ResNet blocks (``conv1``/``bn1``, ...). Each folded BatchNorm becomes an
    ``nn.Identity``; the model's output stays the same within float rounding.

    Raises:
        ValueError: the model is in training mode (BatchNorm then uses batch statistics).

    Example:
        >>> net = nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4), nn.ReLU()).eval()
        >>> fold_batch_norms(net)
        Sequential(
          (0): Conv2d(3, 4, kernel_size=(3, 3), stride=(1, 1))
          (1): Identity()
          (2): ReLU()
        )
    """
    if any(m.training for m in model.modules() if isinstance(m, nn.BatchNorm2d)):
        raise ValueError("fold_batchnorm needs the model in eval mode (call model.eval() first)")
    for module in list(model.modules()):
        if isinstance(module, (BasicBlock, Bottleneck)):
            for i in (1, 2, 3):
                conv, bn = getattr(module, f"conv{i}", None), getattr(module, f"bn{i}", None)
                if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    _fold_into(conv, bn)
                    setattr(module, f"bn{i}", nn.Identity())
        elif isinstance(module, (nn.Sequential, ConvBNAct)):
            children = list(module._modules.items())
            for (_, conv), (name, bn) in zip(children, children[1:]):
                if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    _fold_into(conv, bn)
                    module._modules[name] = nn.Identity()
    return model


class Autocast(nn.Module):
    """Run ``net`` under ``torch.autocast`` (bfloat16 by default) and give its output back in float32.

    Attributes the wrapped network has (``hints``, ``matching``, ``sequence``, ...) are reached through
    the wrapper, so code that inspects a backend keeps working.

    Example:
        >>> net = Autocast(nn.Conv2d(3, 2, 1))
        >>> net(torch.rand(1, 3, 4, 4)).dtype
        torch.float32
    """

    def __init__(self, net: nn.Module, dtype: torch.dtype = torch.bfloat16) -> None:
        super().__init__()
        self.net = net
        self.dtype = dtype

    def __getattr__(self, name: str):
        try:
            return super().__getattr__(name)
        except AttributeError:
            return getattr(super().__getattr__("net"), name)

    def _device_type(self, args) -> str:
        tensors = [a for a in args if isinstance(a, torch.Tensor)]
        return tensors[0].device.type if tensors else "cpu"

    def forward(self, *args, **kwargs):
        with torch.autocast(self._device_type(args), dtype=self.dtype):
            out = self.net(*args, **kwargs)
        return _to_float(out)

    def sequence(self, *args, **kwargs):
        with torch.autocast(self._device_type(args), dtype=self.dtype):
            out = self.net.sequence(*args, **kwargs)
        return _to_float(out)


def _to_float(out):
    if isinstance(out, torch.Tensor):
        return out.float() if out.is_floating_point() else out
    if isinstance(out, (list, tuple)):
        return type(out)(_to_float(o) for o in out)
    return out


def cpu_has_bf16() -> bool:
    """Whether this machine's CPU multiplies bfloat16 natively (AVX512-BF16 or AMX-BF16, Linux ``/proc/cpuinfo``);
    without it PyTorch emulates bfloat16 on the CPU, which is slower than float32."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def optimize_for_inference(model: nn.Module, channels_last: bool = True, fold_batchnorm: bool = True,
                           bf16: bool | str = False, inplace: bool = False) -> nn.Module:
    """A copy of ``model`` (eval mode) made cheaper to run, with the same output within float tolerance.

    Args:
        model: any network, e.g. :class:`~mestereo.Du2CNN` or the :class:`~mestereo.models.scaled.ScaledStereo`
            that wraps one.
        channels_last: convolution weights laid out channels-last (the layout the networks' activations use).
        fold_batchnorm: every BatchNorm after a convolution folded into it (:func:`fold_batch_norms`).
        bf16: run under bfloat16 autocast (:class:`Autocast`): ``True``, ``False``, or ``"auto"`` (only where the
            CPU multiplies bfloat16 natively, :func:`cpu_has_bf16`, or on a CUDA GPU with bfloat16). Off by
            default: it moves the disparities (``docs/speed_network.md`` has the figures).
        inplace: transform ``model`` itself instead of a copy.

    The returned model is for inference: its state dict differs from the trained one where BatchNorm
    was folded (save the original, not this).

    Example:
        >>> from mestereo.models.mbconv import MBConv
        >>> block = MBConv(8, 8).eval()
        >>> fast = optimize_for_inference(block)
        >>> x = torch.rand(1, 8, 6, 6)
        >>> torch.allclose(fast(x), block(x), atol=1e-5)
        True
    """
    if bf16 not in (True, False, "auto"):
        raise ValueError(f"bf16 must be True, False or 'auto', got {bf16!r}")
    net = model if inplace else copy.deepcopy(model)
    net.eval()
    if fold_batchnorm:
        fold_batch_norms(net)
    if channels_last:
        for param in net.parameters():
            if param.ndim == 4:
                param.data = param.data.contiguous(memory_format=torch.channels_last)
    if bf16 == "auto":
        param = next(net.parameters(), None)
        on_cuda = param is not None and param.is_cuda
        bf16 = (on_cuda and torch.cuda.is_bf16_supported()) or (not on_cuda and cpu_has_bf16())
    return Autocast(net) if bf16 else net
