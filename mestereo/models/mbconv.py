"""EfficientNet building blocks: convolution-BatchNorm-SiLU, squeeze-and-excitation, and the MBConv block."""

from __future__ import annotations

import torch
from torch import nn


def fold_conv_bn(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> tuple[torch.Tensor, torch.Tensor]:
    """The weight and bias of one convolution equal to ``bn(conv(x))`` with ``bn`` in eval mode.

    ``bn`` scales output channel ``o`` by ``g_o = gamma_o / sqrt(var_o + eps)`` and shifts it by
    ``beta_o - g_o * mean_o``: so ``W'_o = g_o * W_o`` and ``b'_o = g_o * (b_o - mean_o) + beta_o``.
    Computed in float64 and returned in the convolution's dtype, without autograd.

    Example:
        >>> conv, bn = nn.Conv2d(2, 3, 3, bias=False), nn.BatchNorm2d(3).eval()
        >>> _ = nn.init.uniform_(bn.running_var, 0.5, 2.0)
        >>> w, b = fold_conv_bn(conv, bn)
        >>> x = torch.rand(1, 2, 5, 5)
        >>> torch.allclose(nn.functional.conv2d(x, w, b), bn(conv(x)), atol=1e-6)
        True
    """
    if not isinstance(conv, nn.Conv2d) or not isinstance(bn, nn.BatchNorm2d):
        raise TypeError(f"need an nn.Conv2d and an nn.BatchNorm2d, got {type(conv).__name__}, {type(bn).__name__}")
    if conv.out_channels != bn.num_features:
        raise ValueError(f"the convolution gives {conv.out_channels} channels, the BatchNorm takes {bn.num_features}")
    if bn.running_mean is None or bn.running_var is None:
        raise ValueError("the BatchNorm keeps no running statistics (track_running_stats=False): nothing to fold")
    dtype = conv.weight.dtype
    with torch.no_grad():
        gain = bn.running_var.double().add(bn.eps).rsqrt()
        if bn.weight is not None:
            gain = gain * bn.weight.double()
        shift = -bn.running_mean.double() * gain
        if bn.bias is not None:
            shift = shift + bn.bias.double()
        weight = conv.weight.double() * gain.view(-1, *([1] * (conv.weight.ndim - 1)))
        bias = shift if conv.bias is None else shift + conv.bias.double() * gain
    weight = weight.to(dtype)
    if conv.weight.is_contiguous(memory_format=torch.channels_last) and weight.ndim == 4:
        weight = weight.contiguous(memory_format=torch.channels_last)
    return weight, bias.to(dtype)


def conv_bn(conv: nn.Conv2d, bn: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``bn(conv(x))``; in inference (eval mode, no gradients wanted) as one convolution with the BatchNorm
    folded in (:func:`fold_conv_bn`): one pass over the activations less, the same within float rounding.

    Example:
        >>> conv, bn = nn.Conv2d(2, 3, 3, bias=False), nn.BatchNorm2d(3).eval()
        >>> x = torch.rand(1, 2, 5, 5)
        >>> with torch.no_grad():
        ...     torch.allclose(conv_bn(conv, bn, x), bn(conv(x)), atol=1e-6)
        True
    """
    if (not isinstance(bn, nn.BatchNorm2d) or bn.training or bn.running_mean is None
            or (torch.is_grad_enabled() and (x.requires_grad or any(p.requires_grad for p in (conv.weight, bn.weight)
                                                                     if p is not None)))):
        return bn(conv(x))
    weight, bias = fold_conv_bn(conv, bn)
    return conv._conv_forward(x, weight, bias)


class ConvBNAct(nn.Sequential):
    """``k x k`` convolution (no bias), BatchNorm, and SiLU (or no activation when ``act=False``).

    In inference (eval mode, no gradients wanted) the BatchNorm is folded into the convolution on the fly
    (:func:`conv_bn`); the parameters stay as they are.

    Example:
        >>> ConvBNAct(3, 8, 3, stride=2)(torch.rand(1, 3, 16, 16)).shape
        torch.Size([1, 8, 8, 8])
    """

    def __init__(
        self, in_channels: int, out_channels: int, kernel_size: int, stride: int = 1, groups: int = 1, act: bool = True
    ) -> None:
        super().__init__(
            nn.Conv2d(in_channels, out_channels, kernel_size, stride, kernel_size // 2, groups=groups, bias=False),
            nn.BatchNorm2d(out_channels),
            nn.SiLU(inplace=True) if act else nn.Identity(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if len(self) != 3:  # modified by hand: run what is there
            return super().forward(x)
        return self[2](conv_bn(self[0], self[1], x))


class SqueezeExcitation(nn.Module):
    """Channel attention: ``x * sigmoid(W2 silu(W1 mean_hw(x)))``, ``(B, C, H, W)`` -> same shape.

    Example:
        >>> SqueezeExcitation(16, 4)(torch.rand(2, 16, 5, 5)).shape
        torch.Size([2, 16, 5, 5])
    """

    def __init__(self, channels: int, squeezed: int) -> None:
        super().__init__()
        self.reduce = nn.Conv2d(channels, squeezed, 1)
        self.expand = nn.Conv2d(squeezed, channels, 1)

    def forward(self, x: torch.Tensor, inplace: bool = False) -> torch.Tensor:
        """``inplace=True`` scales ``x`` itself (for a temporary, in inference)."""
        scale = x.mean(dim=(-2, -1), keepdim=True)
        scale = torch.sigmoid(self.expand(nn.functional.silu(self.reduce(scale))))
        return x.mul_(scale) if inplace else x * scale


class MBConv(nn.Module):
    """Mobile inverted bottleneck (EfficientNet-B0): 1x1 expansion, depthwise ``k x k``, squeeze-and-excitation,
    linear 1x1 projection, and an identity skip between the narrow ends when the shape is kept.

    Args:
        in_channels, out_channels: the narrow (block input and output) widths.
        kernel_size: depthwise kernel (3 or 5 in B0).
        stride: 1 or 2 (on the depthwise convolution).
        expand_ratio: wide width = ``in_channels * expand_ratio``; 1 drops the expansion convolution.
        se_ratio: squeeze width = ``max(1, int(in_channels * se_ratio))``; 0 drops the SE.

    Example:
        >>> MBConv(16, 24, kernel_size=3, stride=2, expand_ratio=6)(torch.rand(1, 16, 32, 32)).shape
        torch.Size([1, 24, 16, 16])
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 3,
        stride: int = 1,
        expand_ratio: float = 6,
        se_ratio: float = 0.25,
    ) -> None:
        super().__init__()
        _check_block(kernel_size, stride)
        wide = max(1, round(in_channels * expand_ratio))
        self.expand = ConvBNAct(in_channels, wide, 1) if wide != in_channels else nn.Identity()
        self.depthwise = ConvBNAct(wide, wide, kernel_size, stride, groups=wide)
        self.se = SqueezeExcitation(wide, _squeezed(in_channels, se_ratio)) if se_ratio > 0 else nn.Identity()
        self.project = ConvBNAct(wide, out_channels, 1, act=False)
        self.has_skip = stride == 1 and in_channels == out_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not _inference(x, self):
            out = self.project(self.se(self.depthwise(self.expand(x))))
            return out + x if self.has_skip else out
        out = self.project(_excite(self.se, self.depthwise(self.expand(x))))
        return out.add_(x) if self.has_skip else out


class FusedMBConv(nn.Module):
    """Fused mobile inverted bottleneck (EfficientNetV2): the 1x1 expansion and the depthwise ``k x k`` of
    :class:`MBConv` replaced by one dense ``k x k`` convolution, then squeeze-and-excitation and the linear
    1x1 projection (no projection when ``expand_ratio == 1``), with the same skip between the narrow ends.

    At high resolution and small widths a dense convolution runs far closer to the machine's peak
    than a depthwise one, which is memory-bound; EfficientNetV2 uses it in its early stages.

    Example:
        >>> FusedMBConv(16, 24, kernel_size=3, stride=2, expand_ratio=4)(torch.rand(1, 16, 32, 32)).shape
        torch.Size([1, 24, 16, 16])
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 3,
        stride: int = 1,
        expand_ratio: float = 4,
        se_ratio: float = 0.0,
    ) -> None:
        super().__init__()
        _check_block(kernel_size, stride)
        wide = max(1, round(in_channels * expand_ratio))
        # Without expansion the dense convolution goes straight to the output width.
        conv_out = out_channels if wide == in_channels else wide
        self.expand = ConvBNAct(in_channels, conv_out, kernel_size, stride)
        self.se = SqueezeExcitation(conv_out, _squeezed(in_channels, se_ratio)) if se_ratio > 0 else nn.Identity()
        self.project = nn.Identity() if wide == in_channels else ConvBNAct(wide, out_channels, 1, act=False)
        self.has_skip = stride == 1 and in_channels == out_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not _inference(x, self):
            out = self.project(self.se(self.expand(x)))
            return out + x if self.has_skip else out
        out = self.project(_excite(self.se, self.expand(x)))
        return out.add_(x) if self.has_skip else out


def _inference(x: torch.Tensor, block: nn.Module) -> bool:
    """No gradient wanted and eval mode: the blocks may then work in place on their own temporaries."""
    if block.training:
        return False
    return not torch.is_grad_enabled() or not (x.requires_grad or any(p.requires_grad for p in block.parameters()))


def _excite(se: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``se(x)``, in place when ``se`` is a :class:`SqueezeExcitation` (``x`` is a block's own temporary)."""
    return se(x, inplace=True) if isinstance(se, SqueezeExcitation) else se(x)


def _squeezed(in_channels: int, se_ratio: float) -> int:
    return max(1, int(in_channels * se_ratio))


def _check_block(kernel_size: int, stride: int) -> None:
    if stride not in (1, 2):
        raise ValueError(f"stride must be 1 or 2, got {stride}")
    if kernel_size % 2 != 1:
        raise ValueError(f"kernel_size must be odd, got {kernel_size}")
