"""Files the apps write (pictures, PFM, tables) and where: Hydra's output folder."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import Dataset

from mestereo.apps.rundir import check_writable
from mestereo.data.pfm import write_pfm
from mestereo.errors import UserError, user_input
from mestereo.evaluation import visualize as vis
from mestereo.evaluation.scene import SceneResult
from mestereo.hdr import save_radiance, tonemap_reinhard
from mestereo.image import write_png


def output_dir() -> Path:
    """The running Hydra job's output folder (``hydra.run.dir``, or the job's folder in a multirun).

    A :class:`UserError` when the folder holds another run's results (see :mod:`mestereo.apps.rundir`)."""
    folder = Path(HydraConfig.get().runtime.output_dir)
    check_writable(folder)
    return folder


def open_dataset(cfg: DictConfig) -> Dataset:
    """``cfg.data.dataset``, instantiated; a :class:`UserError` for a missing ``data.root``, a reader's
    complaint (missing folder, bad file) or a data set without scenes."""
    if OmegaConf.is_missing(cfg.data, "root"):
        raise UserError(f"data={choice('data')} needs data.root=<folder>")
    with user_input(f"data={choice('data')}"):
        dataset = instantiate(cfg.data.dataset)
        count = len(dataset)
    if count == 0:
        raise UserError(f"data={choice('data')}: no scene found")
    return dataset


def choice(group: str) -> str:
    """The option chosen for config group ``group`` in the running job (e.g. ``fusion`` -> ``fixed``)."""
    return str(HydraConfig.get().runtime.choices.get(group, "?"))


def scene_folder(index: int, name: str) -> str:
    """``003-Motorcycle``: the scene's number and its name, safe as one folder name."""
    return f"{index + 1:03d}-" + (re.sub(r"[^\w.-]+", "_", name).strip("_") or "scene")


def write_map_pfm(path: str | Path, values: torch.Tensor) -> Path:
    """A disparity or depth map ``(1, H, W)`` as a grey PFM; holes (NaN) are stored as ``inf``, the
    Middlebury files' "unknown"."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    v = values.detach().to("cpu", torch.float32)[0].numpy()
    write_pfm(path, np.where(np.isfinite(v), v, np.inf).astype(np.float32))
    return path


def write_scene_pictures(
    folder: str | Path, result: SceneResult, oracle: torch.Tensor | None = None
) -> list[Path]:
    """Colour-mapped disparities (one scale: the ground truth's, else the fused map's), weight maps,
    the fused image and an overview grid of them all, with the Reinhard tone-mapped radiance beside the
    Mertens fusion when ``result.radiance`` is set (:func:`~mestereo.evaluation.scene.with_radiance`). Returns
    the files written."""
    folder = Path(folder)
    spread = 0.0 if result.gt is not None else 1.0  # the fused map's outliers should not set the scale
    vmin, vmax = vis.disparity_range(result.gt, result.fused, percentile=spread)
    colour = lambda d: vis.colorize(d, vmin, vmax)  # noqa: E731
    written = []
    lefts, disps, weights = [], [], []
    for k, name in enumerate(result.labels):
        disp, weight = colour(result.disparities[k]), vis.grey(result.weights[k])
        written.append(write_png(folder / f"exp{k + 1}_disparity.png", disp))
        written.append(write_png(folder / f"exp{k + 1}_weight.png", weight))
        lefts.append((f"{name}: left image", vis.rgb(result.left[k])))
        disps.append((f"{name}: disparity", disp))
        weights.append((f"{name}: weight", weight))
    fused, image = colour(result.fused), vis.rgb(result.fused_image)
    written.append(write_png(folder / "fused_disparity.png", fused))
    written.append(write_png(folder / "fused_image.png", image))
    last_row = [("fused image (Mertens)", image)]
    if result.radiance is not None:
        tonemap = tonemap_reinhard if result.tonemap is None else result.tonemap  # hdr.tonemap
        last_row.append(("HDR radiance (Reinhard)", vis.rgb(tonemap(result.radiance[None].float())[0])))
    last_row.append(("fused disparity", fused))
    if result.gt is not None:
        gt = colour(result.gt)
        written.append(write_png(folder / "gt_disparity.png", gt))
        last_row.append(("ground truth", gt))
    if oracle is not None:
        picked = colour(oracle)
        written.append(write_png(folder / "oracle_disparity.png", picked))
        last_row.append(("oracle (per-pixel best exposure)", picked))
    overview = vis.grid([lefts, disps, weights, last_row])
    written.append(write_png(folder / "overview.png", overview))
    return written


def write_radiance(folder: str | Path, result: SceneResult, exr: bool | None = None) -> list[Path]:
    """The left view's radiance map, when ``result`` has one: ``fused_radiance.hdr``, ``.exr`` (``exr``:
    ``None`` when the ``openexr`` package is installed) and a ``.png`` tone-mapped by ``result.tonemap``
    (:func:`~mestereo.hdr.save_radiance`). Returns the files written."""
    if result.radiance is None:
        return []
    try:
        return save_radiance(folder, result.radiance, exr=exr, tonemap=result.tonemap)
    except ImportError as error:  # hdr.exr=true without the package
        raise UserError(f"hdr.exr=true: {error}") from None


#: Errors (px) shown from dark blue (0) to dark red (this value and more) in the disagreement map.
DISAGREEMENT_SCALE = 8.0


def write_agreement_pictures(folder: str | Path, result: SceneResult, reference: torch.Tensor) -> list[Path]:
    """A scene without ground truth against the reference's left-right consistent pixels ``reference``
    ``(1, H, W)`` (NaN elsewhere): the left image, the reference, the fused map (one colour scale, the
    reference's), the disagreement ``|fused - reference|`` (0 to :data:`DISAGREEMENT_SCALE` px, black where
    the reference has no consistent pixel) and an overview of the four. Returns the files written."""
    folder = Path(folder)
    vmin, vmax = vis.disparity_range(reference, result.fused, percentile=1.0)
    # one exposure: its own left image; several: their Mertens fusion
    image = vis.rgb(result.left[0] if result.left.shape[0] == 1 else result.fused_image)
    ours = vis.colorize(result.fused, vmin, vmax)
    sgbm = vis.colorize(reference, vmin, vmax)
    disagreement = vis.colorize((result.fused - reference).abs(), 0.0, DISAGREEMENT_SCALE)
    tiles = [("left image", image, "left.png"), ("SGBM, left-right consistent", sgbm, "sgbm_disparity.png"),
             ("fused disparity", ours, "fused_disparity.png"),
             (f"|fused - SGBM|, 0-{DISAGREEMENT_SCALE:g} px", disagreement, "disagreement.png")]
    written = [write_png(folder / name, tile) for _, tile, name in tiles]
    overview = vis.grid([[(t, tile) for t, tile, _ in tiles[:2]], [(t, tile) for t, tile, _ in tiles[2:]]])
    written.append(write_png(folder / "overview.png", overview))
    return written
