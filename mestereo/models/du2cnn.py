"""Du2CNN: the dual-encoder single-decoder stereo network of MEStereo-Du2CNN (section III-A of the paper)."""

from __future__ import annotations

import os
import threading
from collections.abc import Mapping
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from mestereo._checks import check_float, check_range, check_shape, check_tensor
from mestereo.models.cost_head import CostVolumeHead
from mestereo.models.decoder import Decoder
from mestereo.models.dual_encoder import DualEncoder
from mestereo.models.guidance import check_tolerance, drop_hints, trust_hints
from mestereo.models.matching_head import MatchingHead
from mestereo.models.mono import IMAGENET_MEAN, IMAGENET_STD, MonoDepthClues
from mestereo.models.padding import crop_to, pad_to_multiple
from mestereo.stereo.holes import check_count, check_hole_rule, check_window, fill_hint_holes
from mestereo.stereo.sgbm import SGBMStereo

ENCODER_INPUTS = ("clues", "rgb", "rgb_clues")


def check_pair(pair: torch.Tensor, name: str = "pair") -> None:
    """A stereo pair: ``(B, 2, 3, H, W)`` float in [0, 1], view 0 the left (reference) image."""
    check_tensor(pair, name)
    check_shape(pair, name, "B,V,C,H,W", V=2, C=3)
    check_float(pair, name)
    check_range(pair, name)


class Du2CNN(nn.Module):
    """Stereo pair ``(B, 2, 3, H, W)`` in [0, 1] -> disparity ``(B, 1, H, W)`` in pixels (left reference, >= 0).

    Each view goes through the monocular depth-clue network (:class:`~mestereo.MonoDepthClues`, one
    batch for both views); the clues (each pair standardised jointly, since MiDaS-style clues are
    defined up to scale and shift), the RGB images, or both, feed two encoders with separate weights
    (:class:`~mestereo.DualEncoder`) whose features are multiplied element-wise at every resolution;
    the :class:`~mestereo.models.decoder.Decoder` turns them into a disparity relative to the image
    width (or to ``disparity_scale``), scaled here to pixels. Inputs are replicate-padded to a
    multiple of 32 and the result is cropped back, so any ``H, W >= 1`` works; device and dtype follow the input.
    An input of another floating dtype than the model's (float16, bfloat16, float64 into a float32 model) is
    converted to the model's dtype on entry and the disparity back to the input's dtype.

    Args:
        mono: the depth-clue network (default: ``MonoDepthClues("resnet18")``). Not built and not used
            when ``encoder_input="rgb"``.
        encoder_input: ``"clues"`` (the paper), ``"rgb"`` or ``"rgb_clues"`` (both, concatenated).
        mono_scale: size of the image the clue network sees, relative to the input (1 = full size);
            the clues are resized back bilinearly. Below 1 it trades clue detail for speed (the
            clue network is most of the cost).
        encoder: keyword arguments of :class:`~mestereo.DualEncoder` / ``MBConvEncoder``
            (``shared_weights``, ``stem_channels``, ``widths``, ``depths``, ``kernels``, ``strides``,
            ``expansions``, ``se_ratio``, ``fused``; defaults: EfficientNet-B0, unshared).
        decoder: keyword arguments of the decoder (``channels``, ``min_channels``, ``init_disparity``,
            ``upsample_disparity``).
        disparity_scale: pixels per unit of the decoder's output. ``None`` (the default): the image
            width, so the output is a fraction of the width, as when one model is trained across
            resolutions. A number makes the disparities pixels whatever the width, what a network
            that matches through a correlation (``encoder.correlation_levels``) computes; the
            decoder's ``init_disparity`` is then a fraction of this number.
        cost_head: ``{"level": i, "channels": c, "layers": k}``, optional: a coarse disparity from the
            encoder's cost volume at feature level ``i`` (the
            :class:`~mestereo.models.cost_volume.CostVolume` of :meth:`~mestereo.DualEncoder.encode`, read
            in input pixels by :class:`~mestereo.models.cost_head.CostVolumeHead`, a soft arg-max over the
            candidates) that the decoder refines instead of predicting the disparity from nothing. Needs
            ``i`` in ``encoder["correlation_levels"]``; the decoder's head then starts at zero, and
            ``disparity_scale=1`` keeps its softplus near the identity.
        matching: keyword arguments of :class:`~mestereo.models.matching_head.MatchingHead`, optional:
            the disparity comes from a siamese correlation volume at 1/4 with a mode read-out,
            refinements on local cost lookups and convex upsampling (sharp edges, thin structures),
            the decoder giving its context features at 1/4 instead of a disparity. Excludes
            ``cost_head``; the output is in pixels (``disparity_scale`` is not used).
        guidance: ``{"sgbm": {...}, "keep": [lo, hi], "none": p}``, optional (needs ``matching``): the
            network takes hints, the left-right-checked disparity of
            :class:`~mestereo.stereo.SGBMStereo` (its keyword arguments in ``sgbm``), computed on the fly;
            in training a share in ``keep`` of them survives per pair and a pair gets none with
            probability ``none``, so it learns to use them rather than to copy them.
        hints: run the matcher and pass its hints (with ``guidance``); ``False`` runs the same weights
            with no hints at all (as in training with probability ``none``).
        trust_hints: (with hints, at inference) where a hint is valid and the output departs from it by more
            than this many pixels, the output takes the hint (:func:`~mestereo.models.guidance.trust_hints`);
            ``None``: the network's output as it is. Training never applies it, nor does ``hints=False``.
        holes: (with hints, at inference) where the matcher left a hole: ``"cap"``, the output is never nearer
            than the background of its row (the farther of the nearest hints left and right), ``"background"``,
            it is that background (:func:`~mestereo.stereo.holes.fill_hint_holes`); ``None``: the network's
            output as it is. Training never applies it, nor does ``hints=False``.
        holes_window: the rows (odd) over which that background is the median, so that a stray hint does not
            draw a streak.
        holes_neighbours: each side's value is the median of this many nearest hints on the row.

    Example:
        >>> net = Du2CNN(
        ...     MonoDepthClues("resnet18", width=16, features=16, head_channels=8),
        ...     encoder={"widths": [8, 16, 24, 32, 48], "depths": [1, 1, 1, 1, 1],
        ...              "kernels": [3, 3, 3, 3, 3], "strides": [1, 2, 2, 2, 2], "expansions": [1, 2, 2, 2, 2]},
        ...     decoder={"channels": 32},
        ... )
        >>> net(torch.rand(1, 2, 3, 45, 61)).shape
        torch.Size([1, 1, 45, 61])
    """

    def __init__(
        self,
        mono: MonoDepthClues | None = None,
        encoder_input: str = "clues",
        mono_scale: float = 1.0,
        encoder: Mapping[str, Any] | None = None,
        decoder: Mapping[str, Any] | None = None,
        disparity_scale: float | None = None,
        cost_head: Mapping[str, Any] | None = None,
        matching: Mapping[str, Any] | None = None,
        guidance: Mapping[str, Any] | None = None,
        hints: bool = True,
        trust_hints: float | None = None,
        holes: str | None = None,
        holes_window: int = 1,
        holes_neighbours: int = 1,
    ) -> None:
        super().__init__()
        if encoder_input not in ENCODER_INPUTS:
            raise ValueError(f"encoder_input must be one of {ENCODER_INPUTS}, got {encoder_input!r}")
        if not 0 < mono_scale <= 1:
            raise ValueError(f"mono_scale must be in (0, 1], got {mono_scale}")
        if disparity_scale is not None and not disparity_scale > 0:
            raise ValueError(f"disparity_scale must be a positive number of pixels or None, got {disparity_scale}")
        self.encoder_input = encoder_input
        self.disparity_scale = None if disparity_scale is None else float(disparity_scale)
        self.mono_scale = float(mono_scale)
        self.mono = None if encoder_input == "rgb" else (mono if mono is not None else MonoDepthClues("resnet18"))
        in_channels = {"clues": 1, "rgb": 3, "rgb_clues": 4}[encoder_input]
        self.encoder = DualEncoder(in_channels=in_channels, **_plain(encoder))
        if self.encoder.reduction > 32:
            raise ValueError(f"the encoder reduces by {self.encoder.reduction}; at most 32 is supported")
        self.cost_head, self.cost_level, self.matching, self.hint_matcher = None, None, None, None
        if matching is not None:
            if cost_head is not None:
                raise ValueError("matching and cost_head are two ways to read a disparity: give one")
            # the decoder stops at 1/4 and hands its features to the matching head as context
            options = {**_plain(decoder), "upsample_disparity": True, "head": False}
            self.decoder = Decoder(self.encoder.out_channels[1:], **options)
            options = _plain(matching)
            if options.get("features") is None:  # match on the encoders' own features at 1/2 and 1/4
                options["feature_channels"] = self.encoder.left.out_channels[:2]
            self.matching = MatchingHead(self.decoder.out_channels, guided=guidance is not None, **options)
        else:
            self.decoder = Decoder(self.encoder.out_channels, **_plain(decoder))
        if guidance is not None:
            if matching is None:
                raise ValueError("guidance needs a matching head (the hints shape its cost volume)")
            options = dict(guidance)
            self.hint_matcher = SGBMStereo(**dict(options.pop("sgbm", None) or {}))
            self.hint_keep = tuple(float(k) for k in options.pop("keep", (0.5, 0.8)))
            self.hint_none = float(options.pop("none", 0.3))
            if options:
                raise ValueError(f"unknown guidance options {sorted(options)}; known: sgbm, keep, none")
        self.hints = bool(hints)
        if trust_hints is not None and guidance is None:
            raise ValueError("trust_hints needs guidance (a network that takes hints)")
        self.trust_hints = None if trust_hints is None else check_tolerance(trust_hints, "trust_hints")
        if holes is not None and guidance is None:
            raise ValueError("holes needs guidance (a network that takes hints)")
        self.holes = None if holes is None else check_hole_rule(holes, "holes")
        self.holes_window = check_window(holes_window, "holes_window")
        self.holes_neighbours = check_count(holes_neighbours, "holes_neighbours")
        if cost_head is not None:
            options = _plain(cost_head)
            level = int(options.pop("level", 1))
            if self.disparity_scale is None:
                raise ValueError("cost_head needs disparity_scale (pixels, e.g. 1.0): a coarse disparity divided by "
                                 "the width would sit where the softplus is far from the identity")
            if str(level) not in self.encoder.correlations:
                raise ValueError(f"cost_head level {level} has no correlation: add it to "
                                 f"encoder.correlation_levels (now {sorted(map(int, self.encoder.correlations))})")
            self.cost_head = CostVolumeHead(self.encoder.correlations[str(level)].max_disparity, **options)
            self.cost_level = level
            nn.init.zeros_(self.decoder.head.bias)  # the coarse disparity is the starting point

    def forward(self, pair: torch.Tensor) -> torch.Tensor:
        return self.sequence(pair, estimates=False)[-1]

    def sequence(self, pair: torch.Tensor, estimates: bool = True) -> list[torch.Tensor]:
        """Every estimate ``(B, 1, H, W)`` in pixels, coarsest first and the output last (one, unless a
        ``matching`` head refines iteratively): what deep supervision trains on. ``estimates=False``:
        the output alone (the coarser estimates are not upsampled), a list of one."""
        check_pair(pair)
        dtype = next(self.parameters()).dtype
        if pair.dtype != dtype:  # the convolutions need the weights' dtype
            return [d.to(pair.dtype) for d in self.sequence(pair.to(dtype), estimates)]
        if self.matching is not None:
            return self._match(pair, estimates)
        h, w = pair.shape[-2:]
        views = pad_to_multiple(pair, 32).transpose(0, 1).flatten(0, 1)  # (2B, 3, H', W'): lefts, then rights
        # Channels-last runs the convolutions and resizes without layout conversions (much faster on CPU).
        views = views.contiguous(memory_format=torch.channels_last)
        left, right = self.encoder_inputs(views).chunk(2)
        features, volumes = self.encoder.encode(left, right)
        scale = w if self.disparity_scale is None else self.disparity_scale
        coarse = None
        if self.cost_head is not None:
            coarse = self.cost_head(volumes[self.cost_level]) / scale  # input pixels -> the decoder's units
        relative = self.decoder(features, coarse)
        return [(crop_to(relative, h, w) * scale).contiguous()]

    def _match(self, pair: torch.Tensor, estimates: bool = True) -> list[torch.Tensor]:
        h, w = pair.shape[-2:]
        padded = pad_to_multiple(pair, 32)
        hints, worker = None, None
        if self.hint_matcher is not None and self.hints:
            # the classical matcher (OpenCV, which releases the GIL) runs beside the encoder where there is room
            # for it (the network on a GPU, or spare CPU cores): the same result, less wait
            spare = (os.cpu_count() or 1) >= 2 * torch.get_num_threads()
            worker = _Background(self._hints, pair) if pair.device.type != "cpu" or spare else _Ready(self._hints(pair))
        views = padded.transpose(0, 1).flatten(0, 1).contiguous(memory_format=torch.channels_last)
        left, right = self.encoder_inputs(views).chunk(2)
        pairs = self.encoder.views(left, right)
        context = self.decoder.features(self.encoder.fuse(pairs)[1:])
        own = len(self.matching.extractors) > 0
        full = None
        if worker is not None:
            full = hints = worker.result().to(pair.dtype)
            if self.training:
                hints = drop_hints(hints, self.hint_keep, self.hint_none)
            hints = F.pad(hints, (0, padded.shape[-1] - w, 0, padded.shape[-2] - h), value=float("nan"))
        outputs = self.matching(padded[:, 0], padded[:, 1], context, hints, None if own else pairs[:2],
                                estimates=estimates)
        last = len(outputs) - 1
        # disparities are >= 0: the output is clamped, the estimates deep supervision sees are not
        outputs = [crop_to(d.clamp(min=0) if i == last else d, h, w).contiguous() for i, d in enumerate(outputs)]
        if full is not None and not self.training:
            if self.trust_hints is not None:
                outputs[last] = trust_hints(outputs[last], full, self.trust_hints)
            if self.holes is not None:
                outputs[last] = fill_hint_holes(outputs[last], full, self.holes, self.holes_window,
                                                 self.holes_neighbours)
        return outputs

    def _hints(self, pair: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return self.hint_matcher(pair.float())

    def encoder_inputs(self, views: torch.Tensor) -> torch.Tensor:
        """What the encoders see, ``(2B, C, H, W)`` for the views ``(2B, 3, H, W)`` (left images first)."""
        parts = []
        if "rgb" in self.encoder_input:
            mean = views.new_tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
            std = views.new_tensor(IMAGENET_STD).view(1, 3, 1, 1)
            parts.append((views - mean).div_(std))  # in place on the difference: one temporary less
        if "clues" in self.encoder_input:
            if self.mono_scale == 1:
                clues = self.mono(views)
            else:
                small = F.interpolate(views, scale_factor=self.mono_scale, mode="bilinear", align_corners=False)
                clues = F.interpolate(self.mono(small), size=views.shape[-2:], mode="bilinear", align_corners=False)
            clues = clues.unflatten(0, (2, -1))  # (2, B, 1, H, W)
            mean = clues.mean(dim=(0, 2, 3, 4), keepdim=True)
            std = clues.std(dim=(0, 2, 3, 4), keepdim=True)
            parts.append(((clues - mean) / (std + 1e-6)).flatten(0, 1))
        return torch.cat(parts, dim=1) if len(parts) > 1 else parts[0]


class _Background:
    """``fn(*args)`` started in a thread at once; :meth:`result` waits for it (and raises what it raised)."""

    def __init__(self, fn, *args) -> None:
        self._out, self._error = None, None

        def run() -> None:
            try:
                self._out = fn(*args)
            except BaseException as error:  # handed to the caller in result()
                self._error = error

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def result(self):
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._out


class _Ready:
    """A result computed already, with the interface of :class:`_Background`."""

    def __init__(self, value) -> None:
        self._value = value

    def result(self):
        return self._value


def _plain(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Keyword arguments from a mapping (a Hydra ``DictConfig`` too), lists made tuples."""
    return {k: tuple(v) if isinstance(v, (list, tuple)) or type(v).__name__ == "ListConfig" else v
            for k, v in dict(options or {}).items()}
