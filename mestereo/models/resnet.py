"""ResNet / ResNeXt feature encoders in the layout MiDaS checkpoints use.

The torchvision naming inside each stage (``conv1``, ``bn1``, ..., ``downsample.0``) is kept, and the
stem is folded into the first stage as MiDaS does (``layer1 = [conv, bn, relu, maxpool, stage1]``),
so that a state dict saved from MiDaS v2.1 maps onto these modules key for key.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from mestereo.models.mbconv import conv_bn


def conv3x3(in_channels: int, out_channels: int, stride: int = 1, groups: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_channels, out_channels, 3, stride=stride, padding=1, groups=groups, bias=False)


def conv1x1(in_channels: int, out_channels: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_channels, out_channels, 1, stride=stride, bias=False)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with an identity (or 1x1 projection) skip: ResNet-18/34."""

    expansion = 1

    def __init__(self, in_channels: int, channels: int, stride: int = 1, groups: int = 1, base_width: int = 64):
        super().__init__()
        if groups != 1 or base_width != 64:
            raise ValueError("BasicBlock supports only groups=1 and base_width=64")
        self.conv1 = conv3x3(in_channels, channels, stride)
        self.bn1 = nn.BatchNorm2d(channels)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = conv3x3(channels, channels)
        self.bn2 = nn.BatchNorm2d(channels)
        self.downsample = _projection(in_channels, channels * self.expansion, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else conv_bn(self.downsample[0], self.downsample[1], x)
        out = self.relu(conv_bn(self.conv1, self.bn1, x))
        out = conv_bn(self.conv2, self.bn2, out)
        return self.relu(out + identity)


class Bottleneck(nn.Module):
    """1x1 reduce, grouped 3x3 (carrying the stride, as torchvision's ResNet v1.5), 1x1 expand x4."""

    expansion = 4

    def __init__(self, in_channels: int, channels: int, stride: int = 1, groups: int = 1, base_width: int = 64):
        super().__init__()
        width = int(channels * (base_width / 64.0)) * groups
        self.conv1 = conv1x1(in_channels, width)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = conv3x3(width, width, stride, groups)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = conv1x1(width, channels * self.expansion)
        self.bn3 = nn.BatchNorm2d(channels * self.expansion)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = _projection(in_channels, channels * self.expansion, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else conv_bn(self.downsample[0], self.downsample[1], x)
        out = self.relu(conv_bn(self.conv1, self.bn1, x))
        out = self.relu(conv_bn(self.conv2, self.bn2, out))
        out = conv_bn(self.conv3, self.bn3, out)
        return self.relu(out + identity)


def _projection(in_channels: int, out_channels: int, stride: int) -> nn.Sequential | None:
    if stride == 1 and in_channels == out_channels:
        return None
    return nn.Sequential(conv1x1(in_channels, out_channels, stride), nn.BatchNorm2d(out_channels))


class ResNetEncoder(nn.Module):
    """Four-stage ResNet/ResNeXt giving features at 1/4, 1/8, 1/16 and 1/32 of the input size.

    Args:
        block: :class:`BasicBlock` or :class:`Bottleneck`.
        depths: number of blocks in each of the four stages, e.g. ``(2, 2, 2, 2)`` for ResNet-18.
        width: channels of the stem and of the first stage before expansion (64 in the papers);
            stage ``i`` has ``width * 2**i`` channels before the block's expansion.
        groups, width_per_group: ResNeXt cardinality and width (32 and 8 for ResNeXt-101 32x8d).
        in_channels: channels of the input image.

    Shapes:
        ``(B, in_channels, H, W)`` -> four tensors ``(B, out_channels[i], H / 2**(i+2), W / 2**(i+2))``
        (sizes rounded up; pass H, W divisible by 32 for exact halving).

    Example:
        >>> enc = resnet18(width=16)
        >>> [f.shape[1:] for f in enc(torch.rand(1, 3, 64, 64))]
        [torch.Size([16, 16, 16]), torch.Size([32, 8, 8]), torch.Size([64, 4, 4]), torch.Size([128, 2, 2])]
    """

    def __init__(
        self,
        block: type[BasicBlock] | type[Bottleneck],
        depths: Sequence[int],
        width: int = 64,
        groups: int = 1,
        width_per_group: int = 64,
        in_channels: int = 3,
    ) -> None:
        super().__init__()
        if len(depths) != 4 or min(depths) < 1:
            raise ValueError(f"depths must be four positive stage depths, got {tuple(depths)}")
        if width < 1:
            raise ValueError(f"width must be positive, got {width}")
        self._in = width
        stem = [
            nn.Conv2d(in_channels, width, 7, stride=2, padding=3, bias=False),
            nn.BatchNorm2d(width),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, stride=2, padding=1),
        ]
        stages = [
            self._stage(block, width * 2**i, depth, 1 if i == 0 else 2, groups, width_per_group)
            for i, depth in enumerate(depths)
        ]
        self.layer1 = nn.Sequential(*stem, stages[0])
        self.layer2, self.layer3, self.layer4 = stages[1:]
        self.out_channels = tuple(width * 2**i * block.expansion for i in range(4))
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def _stage(self, block, channels, depth, stride, groups, width_per_group) -> nn.Sequential:
        layers = []
        for i in range(depth):
            layers.append(block(self._in, channels, stride if i == 0 else 1, groups, width_per_group))
            self._in = channels * block.expansion
        return nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        stem_conv, stem_bn, *rest = self.layer1  # the stem's BatchNorm folded in inference, as in the blocks
        f1 = conv_bn(stem_conv, stem_bn, x)
        for module in rest:
            f1 = module(f1)
        f2 = self.layer2(f1)
        f3 = self.layer3(f2)
        f4 = self.layer4(f3)
        return [f1, f2, f3, f4]


def resnet18(width: int = 64, in_channels: int = 3) -> ResNetEncoder:
    """ResNet-18 (BasicBlock, 2-2-2-2); ``width`` scales every stage (64 is the standard network)."""
    return ResNetEncoder(BasicBlock, (2, 2, 2, 2), width=width, in_channels=in_channels)


def resnet34(width: int = 64, in_channels: int = 3) -> ResNetEncoder:
    """ResNet-34 (BasicBlock, 3-4-6-3); ``width`` scales every stage (64 is the standard network)."""
    return ResNetEncoder(BasicBlock, (3, 4, 6, 3), width=width, in_channels=in_channels)


def resnext101_32x8d(in_channels: int = 3) -> ResNetEncoder:
    """ResNeXt-101 32x8d (Bottleneck, 3-4-23-3, 32 groups of width 8): the MiDaS v2.1 encoder."""
    return ResNetEncoder(Bottleneck, (3, 4, 23, 3), width=64, groups=32, width_per_group=8, in_channels=in_channels)
