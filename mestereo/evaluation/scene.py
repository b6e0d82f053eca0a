"""One scene through the method: per-exposure disparities, weights, fused disparity and fused image."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import nn

from mestereo.config import config_dir
from mestereo.errors import UserError, user_input
from mestereo.evaluation.adapt import adapt_backend
from mestereo.evaluation.preflight import check_device, check_image_size
from mestereo.hdr import radiance_map
from mestereo.hdr.times import times_from_evs
from mestereo.pipeline import StereoFusionPipeline


@dataclass
class SceneResult:
    """What the pipeline made of one scene (no batch dimension; CPU tensors).

    Attributes:
        name: the scene's name.
        left: left images ``(N, 3, H, W)``, darkest first.
        disparities: per-exposure disparities ``(N, 1, H, W)``, NaN holes.
        weights: fusion weights ``(N, 1, H, W)``.
        fused: fused disparity ``(1, H, W)``.
        fused_image: Mertens fusion of the left images ``(3, H, W)``.
        gt: ground-truth disparity ``(1, H, W)`` (NaN unknown) or ``None``.
        calib: the scene's calibration (``baseline``, ``focal``, ``doffs``, ...) or ``None``.
        evs: the exposure values (EV) when the item gives them, else ``None``.
        times: exposure times ``(N,)`` float64 in seconds (the item's ``times``, else ``2^EV`` of its
            EVs), or ``None`` when neither is known.
        radiance: the left view's linear radiance map ``(3, H, W)`` (:func:`with_radiance`), or ``None``.
        tonemap: the tone mapping of the radiance's previews (``hdr.tonemap``, :func:`with_radiance`); ``None``:
            :func:`~mestereo.hdr.tonemap_reinhard`'s defaults.
    """

    name: str
    left: torch.Tensor
    disparities: torch.Tensor
    weights: torch.Tensor
    fused: torch.Tensor
    fused_image: torch.Tensor
    gt: torch.Tensor | None
    calib: Mapping[str, object] | None
    evs: list[float] | None
    times: torch.Tensor | None = None
    radiance: torch.Tensor | None = None
    tonemap: nn.Module | None = None

    @property
    def labels(self) -> list[str]:
        """One name per exposure: ``"EV -2"``, ... when the EVs are known, else ``"exposure 1"``, ..."""
        if self.evs is not None:
            return [f"EV {e:+g}" for e in self.evs]
        return [f"exposure {k + 1}" for k in range(self.disparities.shape[0])]


def exposure_values(item: Mapping[str, object], n: int) -> list[float] | None:
    """The item's exposure values (``evs``), when it gives one per exposure."""
    evs = item.get("evs")
    if evs is None:
        return None
    evs = [float(e) for e in (evs.tolist() if isinstance(evs, torch.Tensor) else evs)]
    return evs if len(evs) == n else None


def exposure_times(item: Mapping[str, object], n: int) -> torch.Tensor | None:
    """The item's exposure times ``(N,)`` float64: its ``times``, else ``2^EV`` of its EVs; ``None`` when
    it gives neither (one per exposure). A :class:`UserError` for times that do not fit the stack."""
    times = item.get("times")
    if times is None:
        evs = exposure_values(item, n)
        return None if evs is None else times_from_evs(evs)
    times = torch.as_tensor(times, dtype=torch.float64).reshape(-1)
    name = item.get("name", "?")
    if times.numel() != n:
        raise UserError(f"scene {name}: {times.numel()} exposure times for {n} exposures")
    if not bool((times > 0).all()) or not bool(times.isfinite().all()):
        raise UserError(f"scene {name}: exposure times must be positive, got {times.tolist()}")
    if n > 1 and bool((times == times[0]).all()):
        raise UserError(f"scene {name}: all {n} exposure times are {times[0].item():g} s: a radiance map needs "
                        "exposures of different times (check exposures.txt or the images' EXIF)")
    return times


def hdr_config(cfg: DictConfig) -> DictConfig:
    """The ``hdr`` config group of ``cfg`` (``hdr=debevec|robertson|learnable``), else ``conf/hdr/debevec.yaml``."""
    hdr = cfg.get("hdr")
    return hdr if hdr is not None else OmegaConf.load(config_dir() / "hdr" / "debevec.yaml")


def with_radiance(result: SceneResult, hdr: Mapping) -> SceneResult:
    """``result`` with the radiance map of its left view, the HDR half of 3D HDR content, and its tone mapping.

    The response is recovered from the left bracket (``hdr.calibrate``: ``samples``, ``smoothness``) and
    the bracket merged as ``hdr.merge`` says (``method``, ``learnable``: :func:`~mestereo.hdr.radiance_map`);
    ``hdr.tonemap`` (e.g. a :class:`~mestereo.hdr.ReinhardTonemap`) becomes ``result.tonemap``. ``result``
    is returned unchanged for a single exposure or unknown exposure times.
    """
    if result.times is None or result.left.shape[0] < 2:
        return result
    warn_if_times_contradict_brightness(result.left, result.times, result.name)
    merge = hdr["merge"]
    with user_input("hdr"):
        tonemap = None if hdr.get("tonemap") is None else instantiate(hdr["tonemap"])
        radiance, _ = radiance_map(result.left, result.times, method=str(merge["method"]),
                                   learnable=bool(merge.get("learnable", False)),
                                   samples=int(hdr["calibrate"]["samples"]),
                                   smoothness=float(hdr["calibrate"]["smoothness"]))
    return replace(result, radiance=radiance, tonemap=tonemap)


def warn_if_times_contradict_brightness(images: torch.Tensor, times: torch.Tensor, name: str) -> bool:
    """Warn (and return ``True``) when a longer exposure time comes with a darker image: ``images``
    ``(N, 3, H, W)`` in [0, 1], ``times`` ``(N,)``. Times given in the wrong order (an ``exposures.txt`` that
    lists them reversed) would otherwise merge into a wrong, colour-inverted radiance map without a word.

    Example:
        >>> images = torch.stack([torch.full((3, 2, 2), v) for v in (0.2, 0.5, 0.8)])
        >>> warn_if_times_contradict_brightness(images, torch.tensor([1.0, 2.0, 4.0]), "a")
        False
    """
    brightness = images.mean(dim=(1, 2, 3)).double()
    order = torch.argsort(times.double())
    darker = brightness[order][1:] < brightness[order][:-1] - 1e-3  # a longer time, a darker image
    if not bool(darker.any()):
        return False
    logging.getLogger(__name__).warning(
        "scene %s: the exposure times %s do not follow the images' brightness %s (a longer time gives a darker "
        "image): the radiance map will be wrong; check exposures.txt or the EXIF", name,
        [round(float(t), 6) for t in times], [round(float(b), 3) for b in brightness])
    return True


def calibration(item: Mapping[str, object]) -> dict[str, float] | None:
    """The item's ``baseline``, ``focal``, ``doffs`` as floats, or ``None`` when it has no calibration."""
    calib = item.get("calib")
    if not calib:
        return None
    try:
        values = {k: float(calib[k]) for k in ("baseline", "focal", "doffs")}
    except KeyError as missing:
        raise UserError(f"scene {item.get('name', '?')}: calibration has no {missing.args[0]!r}") from None
    if not all(math.isfinite(v) for v in values.values()):
        return None
    return {**dict(calib), **values}


def check_item(item: Mapping[str, object]) -> None:
    """A data-set item in the agreed form, or a :class:`UserError` naming the scene."""
    name = item.get("name", "?")
    stereo = item.get("stereo")
    if not isinstance(stereo, torch.Tensor) or stereo.ndim != 5 or stereo.shape[1:3] != (2, 3):
        shape = tuple(stereo.shape) if isinstance(stereo, torch.Tensor) else type(stereo).__name__
        raise UserError(f"scene {name}: expected a stereo stack of shape (N, 2, 3, H, W), got {shape}")
    check_image_size(*stereo.shape[-2:], name)
    gt = item.get("disparity")
    if isinstance(gt, torch.Tensor) and tuple(gt.shape) != (1, *stereo.shape[-2:]):
        raise UserError(
            f"scene {name}: ground truth of shape {tuple(gt.shape)} does not match the images "
            f"{tuple(stereo.shape[-2:])}"
        )


def build_method(cfg: DictConfig) -> tuple[nn.Module, nn.Module]:
    """The configured pipeline (``cfg.pipeline``: backend + disparity fusion) and image fusion
    (``cfg.image_fusion``), on ``cfg.device``, in evaluation mode."""
    check_device(cfg.device)
    pipeline = instantiate(cfg.pipeline).to(cfg.device).eval()
    image_fusion = instantiate(cfg.image_fusion).to(cfg.device).eval()
    return pipeline, image_fusion


#: Backends that ``evaluate.reference`` may name (the help/harm and agreement columns say "SGBM").
REFERENCES = ("sgbm",)


def reference_backend(cfg: DictConfig) -> DictConfig | None:
    """The reference backend's config (``conf/backend/<evaluate.reference>.yaml``), or ``None`` when
    ``evaluate.reference`` is null."""
    name = cfg.evaluate.get("reference")
    if name is None:
        return None
    if name not in REFERENCES:
        raise UserError(f"evaluate.reference={name}: give one of {', '.join(REFERENCES)}, or null to skip it")
    return OmegaConf.load(config_dir() / "backend" / f"{name}.yaml")


def build_reference(cfg: DictConfig) -> nn.Module | None:
    """The reference pipeline: the ``evaluate.reference`` backend with the evaluated fusion, in evaluation
    mode on ``cfg.device``; ``None`` when ``evaluate.reference`` is null. The reference fuses without
    filling (``fill=False`` where the fusion has the key), so that SGBM's holes stay holes: help / harm are
    counted on the pixels SGBM matched, and bad-3 on its holes is ours where it has none."""
    backend = reference_backend(cfg)
    if backend is None:
        return None
    fusion = cfg.fusion
    if "fill" in fusion:
        fusion = OmegaConf.merge(fusion, {"fill": False})
    return StereoFusionPipeline(instantiate(backend), instantiate(fusion)).to(cfg.device).eval()


def is_reference(cfg: DictConfig) -> bool:
    """Whether the evaluated backend is the reference itself (same config): comparing it with itself is moot."""
    backend = reference_backend(cfg)
    return backend is not None and OmegaConf.to_container(cfg.backend, resolve=True) == OmegaConf.to_container(
        backend, resolve=True
    )


def run_reference(
    reference: nn.Module, item: Mapping[str, object], device: str | torch.device = "cpu"
) -> dict[str, torch.Tensor]:
    """The reference pipeline on one item (no batch dimension, CPU): ``fused`` ``(1, H, W)``, and the per-exposure
    ``left`` and ``right`` view disparities ``(N, 1, H, W)`` (the right ones matched on the mirrored, swapped
    pairs, as :meth:`~mestereo.stereo.SGBMStereo.right_disparity` does), NaN at holes."""
    check_item(item)
    stack = item["stereo"][None].to(device)
    with torch.inference_mode():
        out = reference(stack, return_intermediates=True)
        right = out.get("disparities_right")
        if right is None:
            right = reference.per_exposure_right(stack)
    return {"fused": out["disparity"][0].cpu(), "left": out["disparities"][0].cpu(), "right": right[0].cpu()}


def adapted(pipeline: nn.Module, stack: torch.Tensor, adapt: Mapping | None) -> nn.Module:
    """``pipeline`` with its backend fine-tuned on ``stack`` when ``adapt.enabled`` (the root config's ``adapt:``,
    :func:`mestereo.evaluation.adapt.adapt_backend`); the pipeline itself when it is off."""
    if not adapt or not adapt.get("enabled"):
        return pipeline
    options = {k: adapt[k] for k in ("steps", "lr", "photometric", "proxy") if k in adapt}
    with user_input("adapt"):
        backend = adapt_backend(pipeline.backend, stack, **options)
    return StereoFusionPipeline(backend, pipeline.fusion).eval()


def run_scene(
    pipeline: nn.Module,
    image_fusion: nn.Module,
    item: Mapping[str, object],
    device: str | torch.device = "cpu",
    adapt: Mapping | None = None,
) -> SceneResult:
    """Run ``pipeline`` (a :class:`~mestereo.StereoFusionPipeline`) and the image fusion on one item, the
    backend first adapted to the item's stack when ``adapt`` says so (see :func:`adapted`)."""
    check_item(item)
    stack = item["stereo"][None].to(device)
    pipeline = adapted(pipeline, stack, adapt)
    with torch.inference_mode():
        out = pipeline(stack, return_intermediates=True)
        fused_image = image_fusion(stack[:, :, 0])
    gt = item.get("disparity")
    return SceneResult(
        name=str(item.get("name", "scene")),
        left=stack[0, :, 0].cpu(),
        disparities=out["disparities"][0].cpu(),
        weights=out["weights"][0].cpu(),
        fused=out["disparity"][0].cpu(),
        fused_image=fused_image[0].clamp(0, 1).cpu(),
        gt=gt.float().cpu() if isinstance(gt, torch.Tensor) else None,
        calib=calibration(item),
        evs=exposure_values(item, stack.shape[1]),
        times=exposure_times(item, stack.shape[1]),
    )
