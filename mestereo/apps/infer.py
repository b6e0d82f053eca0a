"""``mestereo infer``: your own multi-exposure stereo images -> fused disparity, depth and a point cloud.

Input: a folder (``data=folder``, the default here: ``data.root=<folder>``, layout in
:mod:`mestereo.data.folder`), or explicit lists of left and right images, darkest exposure first
(``data.root=null data.dataset.left=[a.png,b.png] data.dataset.right=[c.png,d.png]``, optionally
``data.dataset.calib=calib.txt``); any other ``data=`` set works too.

Output, in Hydra's output folder (one subfolder per scene when there are several): the fused
disparity (PFM + colour PNG), every exposure's disparity and weight map (PNG), the Mertens-fused left
image (PNG), an overview, the left view's radiance map when the exposure times are known (EXIF or
``exposures.txt``, see :mod:`mestereo.data.folder`; ``fused_radiance.hdr``, ``.exr`` with the ``hdr``
extra, a tone-mapped ``.png``; ``hdr=robertson`` merges with Robertson's method), and with a calibration
the depth (PFM, in the baseline's unit) and a coloured point cloud (PLY; ``infer.ply_hdr_colors=true``
adds the radiance as float colours) — the RGB-D a 3D HDR display needs. Beside the fused disparity goes
its confidence (``fused_confidence.pfm`` and a grey ``.png``: the fusion's own estimate that a pixel is
right, :func:`~mestereo.fusion.holes.fused_confidence`, 0 where no exposure matched and the fill made the
value); the point cloud keeps the pixels whose confidence is at least ``infer.min_confidence``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig
from tqdm import tqdm

from mestereo.apps.errors import reporting_user_errors
from mestereo.apps.io import (
    choice,
    open_dataset,
    output_dir,
    scene_folder,
    write_map_pfm,
    write_radiance,
    write_scene_pictures,
)
from mestereo.apps.tiling import fit_to_memory
from mestereo.config import config_dir
from mestereo.data.calib import check_depth_range
from mestereo.errors import UserError, user_input
from mestereo.evaluation import visualize as vis
from mestereo.evaluation.scene import SceneResult, build_method, hdr_config, run_scene, with_radiance
from mestereo.fusion.holes import fused_confidence
from mestereo.geometry import disparity_to_depth, disparity_to_points, write_ply
from mestereo.image import write_png


def camera(calib: Mapping[str, object]) -> dict[str, object]:
    """The calibration for :func:`~mestereo.geometry.disparity_to_points`: principal point from cam0."""
    out = dict(calib)
    cam0 = calib.get("cam0")
    if isinstance(cam0, torch.Tensor) and cam0.shape == (3, 3):
        out.setdefault("cx", float(cam0[0, 2]))
        out.setdefault("cy", float(cam0[1, 2]))
    return out


def confidence_of(result: SceneResult) -> torch.Tensor:
    """The fused map's confidence ``(1, H, W)`` in [0, 1] (:func:`~mestereo.fusion.holes.fused_confidence`)."""
    return fused_confidence(result.disparities[None], result.weights[None], result.fused[None])[0]


def write_confidence(folder: Path, confidence: torch.Tensor) -> list[Path]:
    """``fused_confidence.pfm`` and its grey picture ``fused_confidence.png`` (black 0, white 1)."""
    return [write_map_pfm(folder / "fused_confidence.pfm", confidence),
            write_png(folder / "fused_confidence.png", vis.grey(confidence))]


#: The parallax (disparity + doffs, px) below which a pixel has no depth to measure: SGBM resolves 1/16 px.
MIN_DISPARITY = 1.0 / 16.0


def write_outputs(
    folder: Path, result: SceneResult, ply_hdr_colors: bool = False, exr: bool | None = None,
    min_confidence: float = 0.0, min_disparity: float = MIN_DISPARITY,
) -> list[Path]:
    """Every output of one scene; returns the files written.

    The point cloud holds the pixels whose :func:`confidence_of` is at least ``min_confidence`` (0: every
    pixel with a disparity). A pixel whose parallax (its disparity plus the calibration's ``doffs``) is below
    ``min_disparity`` px has no measurable depth: ``depth.pfm`` holds it as unknown (``inf``) and the point
    cloud leaves it out (a fused value of 1e-20 px, a blend of an exposure's 0 with a trace of another's,
    would be a point 1e20 baselines away).

    With ``result.radiance`` (:func:`~mestereo.evaluation.scene.with_radiance`) also ``fused_radiance.hdr``,
    ``.exr`` (``exr``: ``None`` when the ``openexr`` package is installed) and a tone-mapped ``.png``,
    and with ``ply_hdr_colors`` the point cloud carries the radiance as float colours.
    """
    if result.calib is not None:
        with user_input(f"scene {result.name}"):
            check_depth_range(result.fused, result.calib, "calibration")
    written = [write_map_pfm(folder / "fused_disparity.pfm", result.fused)]
    confidence = confidence_of(result)
    written += write_confidence(folder, confidence)
    written += write_scene_pictures(folder, result)
    written += write_radiance(folder, result, exr)
    if result.calib is not None:
        c = camera(result.calib)
        unknown = torch.full_like(result.fused, float("nan"))
        measurable = torch.where(result.fused + c["doffs"] >= min_disparity, result.fused, unknown)
        depth = disparity_to_depth(measurable[None], c["baseline"], c["focal"], c["doffs"])[0]
        written.append(write_map_pfm(folder / "depth.pfm", depth))
        kept = torch.where(confidence >= min_confidence, measurable, unknown)
        points, colors = disparity_to_points(kept[None], result.fused_image[None], c)
        path = folder / "point_cloud.ply"
        radiance = result.radiance.permute(1, 2, 0)[None] if ply_hdr_colors and result.radiance is not None else None
        count = write_ply(path, points, colors, hdr_colors=radiance)
        written.append(path)
        print(f"{result.name}: {count} points in {path.name} (confidence >= {min_confidence:g})")
    else:
        print(f"{result.name}: no calibration, so no depth.pfm or point_cloud.ply "
              "(add a calib.txt with baseline, cam0 or focal, and doffs)")
    return written


def min_confidence(cfg: DictConfig) -> float:
    """``infer.min_confidence`` in [0, 1], or a :class:`~mestereo.errors.UserError`."""
    value = cfg.infer.get("min_confidence", 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
        raise UserError(f"infer.min_confidence={value}: give a number in [0, 1]")
    return float(value)


def run(cfg: DictConfig) -> Path:
    """Infer on ``cfg``'s input; returns the output folder."""
    keep, parallax = min_confidence(cfg), float(cfg.infer.min_disparity)  # its kind: mestereo.apps.options
    scenes = open_dataset(cfg)
    count = len(scenes)
    pipeline, image_fusion = build_method(cfg)
    hdr = hdr_config(cfg)
    out = output_dir()
    seconds = []
    for i in tqdm(range(count), desc="infer", unit="scene", dynamic_ncols=True, disable=count == 1):
        began = time.perf_counter()
        with user_input(f"scene {i + 1}"):
            item = scenes[i]
        fitted = fit_to_memory(pipeline, item, cfg.infer, choice("backend"))
        result = with_radiance(run_scene(fitted, image_fusion, item, cfg.device, cfg.get("adapt")), hdr)
        write_outputs(out if count == 1 else out / scene_folder(i, result.name), result,
                      ply_hdr_colors=bool(cfg.infer.ply_hdr_colors), exr=hdr.get("exr"),
                      min_confidence=keep, min_disparity=parallax)
        seconds.append(time.perf_counter() - began)
    if count > 1:
        print(sequence_rate(seconds))
    print(f"wrote {out}")
    return out


def sequence_rate(seconds: list[float]) -> str:
    """The line ``infer`` prints after a folder of frames: frames per second over all of them (read, match,
    fuse, write), and after the first, whose time includes the warm-up (the model and any compiled graph are
    built once and stay for the next frames).

    Example:
        >>> sequence_rate([2.0, 0.5, 0.5])
        '3 frames in 3.0 s: 1.00 frames/s (2.00 frames/s after the first, whose 2.0 s include the warm-up)'
    """
    total = sum(seconds)
    line = f"{len(seconds)} frames in {total:.1f} s: {len(seconds) / total:.2f} frames/s"
    if len(seconds) > 1:
        rest = seconds[1:]
        line += (f" ({len(rest) / sum(rest):.2f} frames/s after the first, whose {seconds[0]:.1f} s include the "
                 "warm-up)")
    return line


@hydra.main(config_path=str(config_dir()), config_name="infer", version_base="1.3")
def main(cfg: DictConfig) -> None:
    with reporting_user_errors(cfg):
        run(cfg)


if __name__ == "__main__":
    from mestereo.apps.cli import main as cli_main

    raise SystemExit(cli_main(["infer", *sys.argv[1:]]))
