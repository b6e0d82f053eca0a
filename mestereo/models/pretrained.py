"""The shipped Du2CNN weights (``mestereo/weights/``) and the models built from them.

``du2cnn_compact.safetensors`` holds a :class:`~mestereo.Du2CNN` trained by ``mestereo train`` on
procedural multi-exposure scenes; ``du2cnn_compact.json`` beside it holds the network's config
(so the architecture is rebuilt exactly, whatever the current ``conf/model`` says), the training
settings (by default the network runs at the width of its training crops) and the command that
reproduces the weights.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate
from torch import nn

from mestereo.models.checkpoint import latest, load_state_dict_strict, read_identity, read_state_dict
from mestereo.models.du2cnn import Du2CNN
from mestereo.models.inference import optimize_for_inference
from mestereo.models.scaled import ScaledStereo
from mestereo.stereo.sgbm import SGBMStereo

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
#: What gives the right view's disparity (``pretrained_du2cnn(right_view=...)``).
RIGHT_VIEWS = ("network", "sgbm")
DEFAULT_WEIGHTS = WEIGHTS_DIR / "du2cnn_compact.safetensors"


def shipped(weights: str | PathLike | None) -> Path:
    """The weights file or run folder ``weights`` names: ``None`` is the default shipped file, a bare name
    (no folder, no suffix) a shipped file ``mestereo/weights/<name>.safetensors``, anything else a path.

    Example:
        >>> shipped("du2cnn_sharp").name
        'du2cnn_sharp.safetensors'
    """
    if weights is None:
        return DEFAULT_WEIGHTS
    path = Path(weights)
    if len(path.parts) == 1 and not path.suffix and (WEIGHTS_DIR / f"{path}.safetensors").is_file():
        return WEIGHTS_DIR / f"{path}.safetensors"
    return path


def config_path_for(weights: str | PathLike) -> Path:
    """The JSON that goes with a weights file: same name, ``.json``."""
    return Path(weights).with_suffix(".json")


def read_info(weights: str | PathLike | None = None) -> dict:
    """The JSON beside ``weights`` (default: the shipped file): ``du2cnn`` config, ``train`` settings, ``command``."""
    path = config_path_for(DEFAULT_WEIGHTS if weights is None else weights)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the config of the weights is missing (it is written with them by "
                                "mestereo train train.export=<file>.safetensors)")
    return json.loads(path.read_text())


def pretrained_du2cnn(weights: str | PathLike | None = None, scale: float | None = None,
                      width: int | None = None, map_location: str | torch.device = "cpu",
                      hints: bool | None = None, max_disparity: float | str | None = None,
                      optimize: bool | Mapping[str, Any] = False, trust_hints: float | None = None,
                      holes: str | None = None, holes_window: int | None = None,
                      holes_neighbours: int | None = None, right_view: str = "network") -> nn.Module:
    """The trained Du2CNN (default: the shipped compact one), ready for inference.

    Args:
        weights: a ``.safetensors`` file written by ``mestereo train train.export=...`` (its ``.json``
            beside it), a ``mestereo train`` run folder (its latest checkpoint, whose metadata holds
            the architecture), the name of a shipped file (``"du2cnn_sharp"``: see :func:`shipped`), or
            ``None`` for the shipped ``du2cnn_compact.safetensors``.
        scale: resolution the network runs at, relative to the input (1: as it is). Any value other
            than 1 wraps the network in :class:`ScaledStereo`.
        width: the width in pixels the network runs at (inputs that are narrower run as they
            are); when given, ``scale`` is ignored. With neither: a network whose disparities are pixels
            (``disparity_scale`` set) runs on the input as it is; one whose disparities are fractions
            of the width runs at the width of the training crops recorded with the weights (or as it
            is when there were no crops).
        map_location: device of the weights.
        hints: for a network trained with ``guidance``: run its classical matcher and use the hints
            (``True``), or run the same weights without any (``False``); ``None`` keeps the recorded setting.
        max_disparity: the largest disparity (input pixels) the images hold, for a network with a
            matching head: above the range its cost volume covers (``matching.max_disparity``), the
            network runs at ``range / max_disparity`` of the input size, so that large captures stay
            in range. Multiplies ``scale`` when both are given. ``"auto"``: per input, the range SGBM takes
            for its width (``W / 8`` rounded up to 16, :class:`ScaledStereo`'s ``reach``).
        optimize: inference transforms of :func:`~mestereo.models.inference.optimize_for_inference`, applied
            to the loaded network: ``True`` (its defaults), ``False`` (none), or a mapping of its options
            (``channels_last``, ``fold_batchnorm``, ``bf16``). The architecture and the weights file are
            untouched; the disparities stay the same within float tolerance (except with ``bf16``).
        trust_hints: for a network trained with ``guidance``: where a hint is valid and the output departs
            from it by more than this many pixels, take the hint (``Du2CNN(trust_hints=...)``; without hints it
            does nothing); ``None``, the default here: the network's output as it is. The ``du2cnn_guided``
            preset sets 2.
        holes: for a network trained with ``guidance``: where the matcher left a hole, ``"cap"`` keeps the output
            no nearer than the background of its row, ``"background"`` takes that background
            (``Du2CNN(holes=...)``); ``None``, the default here: the network's output as it is. The
            ``du2cnn_guided`` preset sets ``"background"``.
        holes_window: the rows over which that background is the median (``Du2CNN(holes_window=...)``).
        holes_neighbours: how many nearest hints on each side make that side's value (their median).
        right_view: what gives the right view's disparity when a fusion needs it (left-right consistency):
            ``"network"``, the network on the mirrored pair (:meth:`StereoFusionPipeline.per_exposure_right
            <mestereo.pipeline.StereoFusionPipeline.per_exposure_right>`); ``"sgbm"``, for a network trained with
            ``guidance``: its hint matcher alone, with the network's hole rule (``holes="background"`` when
            ``holes`` is set), at the size the network runs at, attached as the returned module's
            ``right_matcher``: a fifth of the network's time or less. The ``du2cnn_guided`` preset keeps
            ``"network"`` (docs/learned_stereo.md: the two tie on held-out scenes).

    Returns:
        A module mapping a pair ``(B, 2, 3, H, W)`` to a disparity ``(B, 1, H, W)``, in eval mode.

    Raises:
        FileNotFoundError: the weights or their JSON are missing.
        ValueError: the weights do not fit the recorded architecture (listing the keys).

    Example:
        >>> net = pretrained_du2cnn()
        >>> net(torch.rand(1, 2, 3, 48, 64)).shape
        torch.Size([1, 1, 48, 64])
    """
    path = shipped(weights)
    if path.is_dir():
        info, state, source = read_run(path)
    else:
        info, state, source = read_info(path), read_state_dict(path), str(path)
    config = dict(info["du2cnn"])
    if config.get("mono"):
        config["mono"] = {**config["mono"], "checkpoint": None}  # the clue network's weights are in the file
    for key, value in (("hints", None if hints is None else bool(hints)), ("trust_hints", trust_hints),
                       ("holes", holes), ("holes_window", holes_window), ("holes_neighbours", holes_neighbours)):
        if value is not None:
            if not config.get("guidance"):
                raise ValueError(f"{key}={value}: the network of {source} was trained without guidance")
            config[key] = value
    if right_view not in RIGHT_VIEWS:
        raise ValueError(f"right_view must be one of {RIGHT_VIEWS}, got {right_view!r}")
    if right_view == "sgbm" and not config.get("guidance"):
        raise ValueError(f"right_view='sgbm': the network of {source} was trained without guidance (no hint matcher)")
    net: Du2CNN = instantiate(config)
    load_state_dict_strict(net, state, source=source)
    hole_rule = {"holes": None if net.holes is None else "background", "holes_window": net.holes_window,
                 "holes_neighbours": net.holes_neighbours}
    net.to(map_location).eval()
    if optimize:
        options = {} if optimize is True else dict(optimize)
        net = optimize_for_inference(net, inplace=True, **options)
    reach = None
    if max_disparity is not None:
        if net.matching is None:
            raise ValueError(f"max_disparity: the network of {source} has no matching head (no fixed range)")
        covered = 4.0 * net.matching.candidates  # the 1/4-resolution volume's reach, in input pixels
        if max_disparity == "auto":
            reach = covered
        elif isinstance(max_disparity, bool) or not isinstance(max_disparity, int | float) or not max_disparity > 0:
            raise ValueError(f"max_disparity must be a positive number of pixels or 'auto', got {max_disparity!r}")
        else:
            scale = (1.0 if scale is None else float(scale)) * min(1.0, covered / float(max_disparity))
    model = _sized(net, info, scale, width, reach)
    if right_view == "sgbm":
        # what the hint matcher gives the network, at the size the network runs at
        matcher = SGBMStereo(**dict(config["guidance"].get("sgbm") or {}), **hole_rule)
        if isinstance(model, ScaledStereo):
            matcher = ScaledStereo(matcher, model.scale, model.width, model.reach).eval()
        model.right_matcher = matcher
    return model


def _sized(net: Du2CNN, info: Mapping, scale: float | None, width: int | None, reach: float | None) -> nn.Module:
    """The network as it runs on an input: as it is, or in a :class:`ScaledStereo`."""
    if reach is not None:
        return ScaledStereo(net, 1.0 if scale is None else float(scale), width, reach=reach).eval()
    if scale is not None and width is None:
        return net if float(scale) == 1 else ScaledStereo(net, float(scale)).eval()
    if width is None and net.disparity_scale is None and net.matching is None:
        # Disparities as fractions of the width: run at the width the network was trained at.
        crop = ((info.get("train") or {}).get("augment") or {}).get("crop")
        width = None if crop is None else int(crop[1])
    return net if width is None else ScaledStereo(net, width=width).eval()


def read_run(folder: Path) -> tuple[dict, dict[str, torch.Tensor], str]:
    """The Du2CNN of a training run's latest checkpoint: its config, its tensors (the pipeline's
    ``backend.*``), and a name for errors."""
    weights, _, step = latest(folder)
    du2cnn = read_identity(weights)["model"]["du2cnn"]
    prefix = "backend."
    state = {k[len(prefix):]: v for k, v in read_state_dict(weights).items() if k.startswith(prefix)}
    return {"du2cnn": du2cnn}, state, f"{weights} (step {step})"
