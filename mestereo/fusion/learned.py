"""A learned disparity fusion: one small CNN, shared by the exposures, says where each exposure is right.

:class:`LearnedFusion` has the interface of :class:`~mestereo.DisparityFusion` (``weights``, ``blend``,
``needs_right``, ``forward``), so :class:`~mestereo.StereoFusionPipeline` and the apps take it as they are.

Per exposure it sees :func:`fusion_features`: its disparity normalised by the stack's median, its
deviation from the other exposures at the pixel, where it is valid, the confidence measures of
:mod:`mestereo.fusion.confidence` (left–right consistency, texture SNR, matcher density), the paper's
well-exposedness and contrast, and its grey image. :class:`FusionNet`, a U-Net at 1/2 and 1/4 of the
input resolution with a per-pixel term at full resolution, maps them to one logit per exposure and pixel;
after every stage each exposure's features are joined by their mean and maximum over the exposures
(Deep Sets), so an exposure is judged against the others, and the result does not depend on their order.
A softmax over the exposures (holes excluded) gives the weights; the blend is the per-pixel weighted
median or mean, with an optional learned residual; ``fill`` fills what no exposure matched, edge-aware
from the left images (:func:`~mestereo.fusion.holes.guided_fill`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import torch
import torch.nn.functional as F
from safetensors.torch import load_file
from torch import nn

from mestereo._checks import state_dict_mismatch
from mestereo.fusion.confidence import check_response, lr_consistency, signal_to_noise, valid_density
from mestereo.fusion.disparity_fusion import _check_inputs
from mestereo.fusion.holes import FillGuide, fill_across_exposures, fill_holes
from mestereo.fusion.masks import all_finite, all_true, any_over, finite
from mestereo.fusion.measures import contrast_weight, grey, well_exposedness
from mestereo.fusion.parameters import check_real
from mestereo.fusion.scratch import Scratch
from mestereo.fusion.weights import weighted_median
from mestereo.numerics import lower_median

#: The per-exposure input channels of the network, in order.
FEATURES = (
    "disparity", "deviation", "valid", "consistency", "snr", "density", "exposure", "contrast", "grey",
    "log_consistency", "log_snr", "log_density", "log_exposure",
)

#: Where the shipped weights live: ``mestereo/weights/<name>.safetensors`` with ``<name>.json`` beside.
WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"


def stack_median(disparities: torch.Tensor) -> torch.Tensor:
    """Median of the valid disparities of each stack: ``(B, N, 1, H, W)`` -> ``(B, 1, 1, 1, 1)``.

    At least 1 px (so that dividing by it is safe), and 1 where the stack has no valid pixel.

    Example:
        >>> stack_median(torch.tensor([2.0, float("nan"), 4.0, 8.0]).view(1, 2, 1, 1, 2)).flatten()
        tensor([4.])
    """
    flat = disparities.detach().flatten(1)
    med = flat.nanmedian(dim=1).values
    med = torch.where(med.isfinite(), med, torch.ones_like(med)).clamp_min(1.0)
    return med.view(-1, 1, 1, 1, 1)


def fusion_features(
    disparities: torch.Tensor,
    images: torch.Tensor,
    disparities_right: torch.Tensor | None = None,
    window: int = 7,
    response: str = "srgb",
    sigma: float = 0.2,
    tau: float = 1.0,
    out: torch.Tensor | None = None,
) -> torch.Tensor:
    """The network's inputs per exposure and pixel: ``(B, N, 1, H, W)``, ``(B, N, 3, H, W)`` -> ``(B, N, 13, H, W)``.

    Channels (:data:`FEATURES`), every one finite and of order 1:

    - ``disparity``: ``d / median - 1`` (the stack's median of valid pixels), clamped to [-4, 4];
    - ``deviation``: ``tanh((d - m) / 2)``, ``m`` the median over the exposures valid at the pixel (px / 2,
      the bad-2 threshold);
    - ``valid``: 1 where the exposure has a disparity, 0 at its holes (which are filled from the other
      exposures, then from around, before the two above are taken);
    - ``consistency``: :func:`~mestereo.fusion.confidence.lr_consistency` with tolerance ``tau``
      (0 without ``disparities_right``);
    - ``snr``: :func:`~mestereo.fusion.confidence.signal_to_noise` over ``window``;
    - ``density``: :func:`~mestereo.fusion.confidence.valid_density` over ``window``;
    - ``exposure``: :func:`~mestereo.fusion.measures.well_exposedness` (``sigma``) of the grey image;
    - ``contrast``: ``log(1 + contrast_weight(d))`` (|Laplacian| of the disparity, median-blurred);
    - ``grey``: the grey image;
    - ``log_consistency``, ``log_snr``, ``log_density``, ``log_exposure``: ``log(max(m, 1e-4)) / 4`` of the four
      measures, so that a linear layer can form the product of their powers (the confident preset's weights).

    ``out``: a tensor of the result's shape and dtype to write the features into (without autograd), e.g. one
    kept between calls (:class:`~mestereo.fusion.scratch.Scratch`); returned.

    Example:
        >>> f = fusion_features(10 + torch.rand(1, 3, 1, 8, 8), torch.rand(1, 3, 3, 8, 8))
        >>> f.shape, bool(f.isfinite().all())
        (torch.Size([1, 3, 13, 8, 8]), True)
    """
    _check_inputs(disparities, images, disparities_right)
    dt = disparities.dtype
    images = images.to(dt)
    complete = all_finite(disparities)
    valid = finite(disparities)
    filled = disparities
    if not complete:
        filled = fill_across_exposures(disparities, valid)
    med = stack_median(disparities).to(dt)
    relative = (filled / med - 1).clamp(-4, 4)
    pixel = lower_median(disparities.unbind(1)).unsqueeze(1)  # of the valid exposures; NaN where none is
    pixel = torch.where(pixel.isfinite(), pixel, filled.mean(1, keepdim=True))
    deviation = torch.tanh((filled - pixel) / 2)
    if disparities_right is None:
        consistency = torch.zeros_like(filled)
    else:
        consistency = lr_consistency(disparities, disparities_right, tau)
    snr = signal_to_noise(images, window, response=response)
    density = valid_density(disparities, window)
    exposure = well_exposedness(images, sigma, mode="grey")
    contrast = torch.log1p(contrast_weight(filled, 3))
    measures = [consistency, snr, density, exposure]
    logs = [torch.log(m.clamp_min(1e-4)) / 4 for m in measures]
    channels = [relative, deviation, valid.to(dt), *measures[:2], density, exposure, contrast, grey(images), *logs]
    channels = [c.to(dt) for c in channels]
    if out is None:
        features = torch.cat(channels, dim=2)
    else:
        shape = (*disparities.shape[:2], len(FEATURES), *disparities.shape[-2:])
        if tuple(out.shape) != shape or out.dtype != dt:
            raise ValueError(f"out must have shape {shape} and dtype {dt}, got {tuple(out.shape)} {out.dtype}")
        features = torch.cat(channels, dim=2, out=out)
    return features.nan_to_num_(nan=0.0, posinf=0.0, neginf=0.0)  # in place: the concatenation is a new tensor


class SetContext(nn.Module):
    """Deep Sets context: each exposure's features joined by their mean and max over the exposures.

    ``(B, N, C, H, W) -> (B, N, C, H, W)``: ``x + relu(conv1x1([x, mean_N x, max_N x]))``. Permuting the
    exposures permutes the output the same way.
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.mix = nn.Conv2d(3 * channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape[:3]
        # the 1x1 convolution of the concatenation, split by its input blocks: the pooled terms are computed
        # once per stack and broadcast over the exposures (no concatenated copy); the bias and the mean's 1 / N
        # go to the pooled terms, which are N times smaller than the exposures' own
        w = self.mix.weight
        own = conv1x1(x.flatten(0, 1), w[:, :c]).unflatten(0, (b, n))
        pooled = conv1x1(x.sum(1), w[:, c : 2 * c] / n, self.mix.bias).add_(conv1x1(x.amax(1), w[:, 2 * c :]))
        mixed = own.add_(pooled[:, None]).relu_()
        if torch.is_grad_enabled():
            return x + mixed
        return mixed.add_(x)  # inference: no autograd needs ``mixed`` kept apart, so the sum reuses its buffer


class FusionNet(nn.Module):
    """Per-exposure logits from per-exposure features: ``(B, N, C, H, W) -> (B, N, 1, H, W)``.

    A U-Net at 1/2 (``channels[0]``) and 1/4 (``channels[1]``) of the input resolution, shared by all
    exposures, with a :class:`SetContext` after every stage; its logits are upsampled (bilinear) and
    added to a per-pixel linear term of the full-resolution features. Any ``H, W >= 1``.

    Example:
        >>> FusionNet(13)(torch.rand(2, 3, 13, 13, 17)).shape
        torch.Size([2, 3, 1, 13, 17])
    """

    def __init__(self, in_channels: int = len(FEATURES), channels: Sequence[int] = (8, 16)) -> None:
        super().__init__()
        c1, c2 = (int(c) for c in channels)
        self.pixel = nn.Conv2d(in_channels, 1, 1)
        self.stem = nn.Conv2d(in_channels, c1, 1)
        self.context1 = SetContext(c1)
        self.down = nn.Conv2d(c1, c2, 3, stride=2, padding=1)
        self.body = nn.Conv2d(c2, c2, 3, padding=1)
        self.context2 = SetContext(c2)
        self.up = nn.Conv2d(c1 + c2, c1, 1)
        self.context3 = SetContext(c1)
        self.head = nn.Conv2d(c1, 1, 1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        b, n, c, h, w = features.shape
        x = features.flatten(0, 1)
        s1 = F.relu(half_linear(x, self.stem.weight, self.stem.bias))
        s1 = self.context1(s1.unflatten(0, (b, n))).flatten(0, 1)
        s2 = F.relu(self.down(s1))
        s2 = F.relu(self.body(s2))
        s2 = self.context2(s2.unflatten(0, (b, n))).flatten(0, 1)
        # the 1x1 convolution of [s1, upsampled s2], split by its input blocks (no concatenated copy); the
        # bilinear upsampling commutes with it, so s2's block runs at 1/4 and its narrower result is upsampled.
        # Bilinear weights sum to 1, so a bias added before an upsampling is the same after it: the up and
        # pixel biases join the smaller maps
        c1 = s1.shape[1]
        up = self.up.weight
        u = conv1x1(s2, up[:, c1:], self.up.bias)
        u = F.interpolate(u, size=s1.shape[-2:], mode="bilinear", align_corners=False)
        u = u.add_(conv1x1(s1, up[:, :c1])).relu_()
        u = self.context3(u.unflatten(0, (b, n))).flatten(0, 1)
        head = conv1x1(u, self.head.weight, self.head.bias + self.pixel.bias)
        logits = F.interpolate(head, size=(h, w), mode="bilinear", align_corners=False)
        return logits.add_(conv1x1(x, self.pixel.weight)).unflatten(0, (b, n))


def conv1x1(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
    """``F.conv2d(x, weight, bias)`` for a 1x1 ``weight (O, C, 1, 1)``: ``(B, C, H, W) -> (B, O, H, W)``, as one
    batched matrix product. For so few channels PyTorch's CPU convolution is far slower (25x with two threads
    for 13 -> 1 channels at 741x500: docs/fusion.md), and a sliced weight sends it down a slower path still.

    Example:
        >>> x, w, b = torch.rand(2, 5, 6, 7), torch.rand(3, 5, 1, 1), torch.rand(3)
        >>> torch.allclose(conv1x1(x, w, b), F.conv2d(x, w, b), atol=1e-6)
        True
    """
    batch, channels, h, w = x.shape
    out_channels = weight.shape[0]
    flat = x.reshape(batch, channels, h * w)
    matrix = weight.reshape(1, out_channels, channels).expand(batch, -1, -1)
    if bias is None:
        return torch.bmm(matrix, flat).view(batch, out_channels, h, w)
    return torch.baddbmm(bias.view(1, -1, 1).expand(batch, -1, h * w), matrix, flat).view(batch, out_channels, h, w)


def half_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
    """A 1x1 convolution of the 2x2 means of ``x``: ``(B, C, H, W) -> (B, C', ceil(H/2), ceil(W/2))``.

    Equal to ``F.conv2d(F.avg_pool2d(x, 2, ceil_mode=True), weight, bias)`` (the last row or column of an
    odd size averages what it has): the 2x2 sums as two strided additions, the 1/4 folded into the weight.
    PyTorch's CPU pooling and a strided convolution each take several times as long for few channels.

    Example:
        >>> x, w = torch.rand(2, 5, 7, 9), torch.rand(4, 5, 1, 1)
        >>> ref = F.conv2d(F.avg_pool2d(x, 2, ceil_mode=True), w)
        >>> torch.allclose(half_linear(x, w), ref, atol=1e-6)
        True
    """
    return conv1x1(_sums_2x2(x), weight / 4, bias)


def _sums_2x2(x: torch.Tensor) -> torch.Tensor:
    """Four times the 2x2 means of ``(..., H, W)``: ``(..., ceil(H/2), ceil(W/2))``; an odd last row or column
    counts twice (its window holds half the pixels), an odd corner four times."""
    h, w = x.shape[-2:]
    rows = x.new_empty(*x.shape[:-2], (h + 1) // 2, w)
    _add_into(rows[..., : h // 2, :], x[..., 0 : h - 1 : 2, :], x[..., 1::2, :])
    if h % 2:
        _add_into(rows[..., -1, :], x[..., -1, :], x[..., -1, :])
    sums = x.new_empty(*rows.shape[:-1], (w + 1) // 2)
    _add_into(sums[..., : w // 2], rows[..., 0 : w - 1 : 2], rows[..., 1::2])
    if w % 2:
        _add_into(sums[..., -1], rows[..., -1], rows[..., -1])
    return sums


def _add_into(out: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> None:
    """``out[...] = a + b``, written straight into ``out`` where no gradient is recorded (``out=`` has none)."""
    if torch.is_grad_enabled() and (a.requires_grad or b.requires_grad):
        out.copy_(a + b)
    else:
        torch.add(a, b, out=out)


def masked_softmax(logits: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Softmax over the exposures (dim 1) of ``logits`` where ``valid``; 0 where not; ``1 / N`` where no
    exposure is valid.

    Example:
        >>> w = masked_softmax(torch.zeros(1, 3, 1, 1, 1), torch.tensor([True, False, True]).view(1, 3, 1, 1, 1))
        >>> w.flatten()
        tensor([0.5000, 0.0000, 0.5000])
    """
    if all_true(valid):
        return logits.softmax(1)  # no hole (a dense matcher): the masks change nothing
    # a pixel without any valid exposure gets equal logits (0): 1 / N after the softmax
    masked = logits.masked_fill(~valid, float("-inf")).masked_fill_(~any_over(valid, 1, keepdim=True), 0.0)
    return masked.softmax(1)


def weighted_mean(disparities: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``sum_k w_k d_k`` over the exposures valid at each pixel: ``(B, N, 1, H, W)`` x2 -> ``(B, 1, H, W)``;
    NaN where none is. The weights of the valid exposures are renormalised to sum 1.

    Example:
        >>> d = torch.tensor([2.0, float("nan"), 6.0]).view(1, 3, 1, 1, 1)
        >>> weighted_mean(d, torch.tensor([0.5, 0.0, 0.5]).view(1, 3, 1, 1, 1)).item()
        4.0
    """
    if all_finite(disparities):  # no hole (a dense matcher): the masks change nothing
        total = weights.sum(1)
        return (weights * disparities).sum(1) / total.masked_fill(total <= 0, 1.0)
    valid = finite(disparities)
    w = weights.masked_fill(~valid, 0.0)
    total = w.sum(1)
    fused = (w * disparities.nan_to_num(0.0, 0.0, 0.0)).sum(1) / total.masked_fill(total <= 0, 1.0)
    return fused.masked_fill(~any_over(valid, 1), float("nan"))


class Residual(nn.Module):
    """A learned correction of the fused map from how the exposures agree with it.

    ``(disparities (B, N, 1, H, W), weights, fused (B, 1, H, W)) -> fused + r``: ``r`` (px) from two 3 x 3
    convolutions of the fused map relative to the stack median, the weighted spread of the exposures
    around it and the largest weight. It starts at 0 (its last layer is zero), so an untrained residual
    changes nothing.
    """

    def __init__(self, channels: int = 8) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, channels, 3, padding=1)
        self.conv2 = nn.Conv2d(channels, 1, 3, padding=1)
        nn.init.zeros_(self.conv2.weight)
        nn.init.zeros_(self.conv2.bias)

    def forward(self, disparities: torch.Tensor, weights: torch.Tensor, fused: torch.Tensor) -> torch.Tensor:
        med = stack_median(disparities)[:, 0].to(fused.dtype)
        known = finite(fused)
        base = torch.where(known, fused, torch.zeros_like(fused))
        valid = finite(disparities)
        d = torch.where(valid, disparities, base[:, None].expand_as(disparities))
        spread = (weights * torch.tanh((d - base[:, None]).abs() / 2)).sum(1)
        x = torch.cat([(base / med - 1).clamp(-4, 4), spread, weights.amax(1)], 1)
        r = self.conv2(F.relu(self.conv1(x))) * med
        return torch.where(known, (base + r).clamp_min(0), fused)


class LearnedFusion(nn.Module):
    """Fuse N disparity maps with weights from a small CNN that compares the exposures.

    ``forward(disparities (B, N, 1, H, W), images (B, N, 3, H, W)[, disparities_right]) -> (B, 1, H, W)``.
    :meth:`weights` computes :func:`fusion_features`, runs :class:`FusionNet` and takes a softmax over the
    exposures: the weights are ``>= 0``, sum to 1 over N, are exactly 0 at an exposure's holes (NaN), and
    permuting the exposures permutes them. :meth:`blend` takes their per-pixel weighted median
    (``method="median"``: one exposure's value, never an average of disagreeing ones) or mean
    (``method="mean"``, differentiable), then the optional :class:`Residual`. Where no exposure is valid
    the output is NaN, or with ``fill`` filled edge-aware from the left images
    (:func:`~mestereo.fusion.holes.fill_holes`: the mean grey of the exposures is the guide). N = 1 returns
    its map (filled with ``fill``). Inputs are checked as by :class:`~mestereo.DisparityFusion`, with the
    same errors. The measures and the blend run in the inputs' dtype, the network in its parameters' (as any
    ``nn.Module``): for float64 throughout, ``.double()`` the module.

    The blend takes only ``(disparities, weights)``; for the edge-aware fill it uses the left images of the
    :meth:`weights` call that made ``weights`` (the very tensor; any other weights, or ``images=`` passed
    to :meth:`blend`, and it uses those images, else a plain push–pull).

    Args:
        consistency: use left–right consistency (then :meth:`weights` needs the right-view disparities).
        method: ``"median"`` or ``"mean"``.
        residual: add the learned :class:`Residual` to the fused map.
        fill: fill the pixels no exposure has instead of NaN.
        fill_sigma: guide colour tolerance of the fill.
        channels: widths of the network at 1/2 and 1/4 resolution.
        window, response, sigma, tau: settings of the measures (see :func:`fusion_features`).
        weights: a ``.safetensors`` file with the network's (and residual's) weights, or the bare name of a
            shipped one (``mestereo/weights/<name>.safetensors``); ``None``: untrained.

    Example:
        >>> fusion = LearnedFusion(consistency=False)
        >>> d = 10 + torch.rand(1, 3, 1, 32, 48)
        >>> fusion(d, torch.rand(1, 3, 3, 32, 48)).shape
        torch.Size([1, 1, 32, 48])
    """

    def __init__(
        self,
        consistency: bool = True,
        method: str = "median",
        residual: bool = False,
        fill: bool = True,
        fill_sigma: float = 0.1,
        channels: Sequence[int] = (8, 16),
        window: int = 7,
        response: str = "srgb",
        sigma: float = 0.2,
        tau: float = 1.0,
        weights: str | PathLike | None = None,
    ) -> None:
        super().__init__()
        check_response(response)
        if method not in ("median", "mean"):
            raise ValueError(f"method must be 'median' or 'mean', got {method!r}")
        if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
            raise ValueError(f"window must be a positive odd integer, got {window!r}")
        for name, value in (("sigma", sigma), ("tau", tau), ("fill_sigma", fill_sigma)):
            if not check_real(value, name) > 0:  # the words of DisparityFusion's checks
                raise ValueError(f"{name} must be positive, got {value!r}")
        if len(channels) != 2 or any(isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in channels):
            raise ValueError(f"channels must be two positive integers, got {channels!r}")
        self.consistency = bool(consistency)
        self.method = method
        self.fill = bool(fill)
        self.fill_sigma = float(fill_sigma)
        self.window = window
        self.response = response
        self.sigma = float(sigma)
        self.tau = float(tau)
        self.net = FusionNet(len(FEATURES), channels)
        self.residual = Residual() if residual else None
        self._guide = FillGuide()
        self._features = Scratch()  # the 13 full-resolution feature maps of each exposure, reused in inference
        if weights is not None:
            self.load(weights)

    @property
    def needs_right(self) -> bool:
        """Whether :meth:`weights` needs the right-view disparities (left–right consistency is on)."""
        return self.consistency

    def load(self, weights: str | PathLike) -> LearnedFusion:
        """Load the network's weights from a ``.safetensors`` file or a shipped name; returns ``self``."""
        path = shipped_weights(weights)
        if not path.is_file():
            raise FileNotFoundError(f"learned fusion weights not found: {path}")
        try:
            state = load_file(str(path), device="cpu")
        except Exception as error:  # safetensors raises its own error types for a damaged file
            raise ValueError(f"cannot read learned fusion weights {path}: {error}") from error
        missing, unexpected, mismatched = state_dict_mismatch(self.state_dict(), state)
        shapes = [f"{k} {have} (this fusion: {want})" for k, have, want in mismatched]
        if missing or unexpected or shapes:
            raise ValueError(f"{path} does not fit this LearnedFusion: missing {missing}, unexpected {unexpected}, "
                             f"other shapes {shapes} (check channels and residual)")
        self.load_state_dict(state)
        return self

    def logits(
        self, disparities: torch.Tensor, images: torch.Tensor, disparities_right: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The network's logit per exposure and pixel ``(B, N, 1, H, W)`` (before the masked softmax)."""
        _check_inputs(disparities, images, disparities_right, self.needs_right)
        right = disparities_right if self.consistency else None
        b, n, _, h, w = disparities.shape
        out = self._features.get((b, n, len(FEATURES), h, w), disparities.dtype, disparities.device)
        features = fusion_features(disparities, images, right, self.window, self.response, self.sigma, self.tau, out)
        param = next(self.net.parameters())
        return self.net(features.to(param.dtype)).to(disparities.dtype)

    def weights(
        self, disparities: torch.Tensor, images: torch.Tensor, disparities_right: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Normalised fusion weights ``(B, N, 1, H, W)``; 0 on invalid pixels, sum 1 over N."""
        w = masked_softmax(self.logits(disparities, images, disparities_right), finite(disparities))
        if self.fill:
            self._guide.remember(w, images)
        return w

    def _fill(self, fused: torch.Tensor, weights: torch.Tensor | None, images: torch.Tensor | None) -> torch.Tensor:
        return fill_holes(fused, finite(fused), self._guide.images_for(weights, images), self.fill_sigma)

    def blend(
        self, disparities: torch.Tensor, weights: torch.Tensor, images: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Weighted median or mean of ``disparities (B, N, 1, H, W)`` with ``weights`` from :meth:`weights`."""
        out = self.combine(disparities, weights)
        if self.residual is not None and disparities.shape[1] > 1:
            out = self.residual(disparities, weights.to(out.dtype), out)
        return self._fill(out, weights, images) if self.fill else out

    def combine(self, disparities: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """The per-pixel weighted median or mean alone (no residual, no fill): ``(B, 1, H, W)``, NaN where no
        exposure is valid; N = 1 returns its map."""
        if disparities.shape[1] == 1:
            return disparities[:, 0]
        if self.method == "median":
            return weighted_median(disparities, weights).clamp_min(0)
        return weighted_mean(disparities, weights).clamp_min(0)

    def forward(
        self, disparities: torch.Tensor, images: torch.Tensor, disparities_right: torch.Tensor | None = None
    ) -> torch.Tensor:
        if disparities.ndim == 5 and disparities.shape[1] == 1:
            _check_inputs(disparities, images, disparities_right)
            return self.blend(disparities, torch.ones_like(disparities), images)
        return self.blend(disparities, self.weights(disparities, images, disparities_right), images)


def shipped_weights(weights: str | PathLike) -> Path:
    """The file ``weights`` names: a bare name (no folder, no suffix) is ``mestereo/weights/<name>.safetensors``.

    Example:
        >>> shipped_weights("learned_fusion_sgbm").name
        'learned_fusion_sgbm.safetensors'
    """
    path = Path(weights)
    if len(path.parts) == 1 and not path.suffix:
        return WEIGHTS_DIR / f"{path}.safetensors"
    return path


def read_weights_info(weights: str | PathLike) -> dict:
    """The JSON written beside a weights file (command, data, scores)."""
    return json.loads(shipped_weights(weights).with_suffix(".json").read_text())
