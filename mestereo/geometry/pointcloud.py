"""Coloured point clouds from a disparity map (Kornia's reprojection) and a PLY writer."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch
from kornia.geometry.depth import depth_to_3d_v2

from mestereo._checks import check_float, check_range, check_same_sizes, check_shape, check_tensor
from mestereo.geometry.depth import CameraValue, disparity_to_depth, per_sample


def camera_matrix(calib: Mapping[str, CameraValue], like: torch.Tensor) -> torch.Tensor:
    """Pinhole intrinsics ``(B, 3, 3)`` from ``calib['focal']``, ``calib['cx']``, ``calib['cy']``.

    ``like`` is the ``(B, 1, H, W)`` map the matrix serves. A missing ``cx`` / ``cy`` defaults to
    the image centre, ``(W - 1) / 2`` / ``(H - 1) / 2`` (pixel centres at integers).
    """
    if "focal" not in calib:
        raise ValueError(f"calib must hold 'focal' (focal length in pixels), got keys {sorted(calib)}")
    batch, height, width = like.shape[0], like.shape[-2], like.shape[-1]
    per_camera = like.new_empty(batch)  # one value per sample
    f = per_sample(calib["focal"], per_camera, "calib['focal']").expand(batch)
    cx = per_sample(calib.get("cx", (width - 1) / 2), per_camera, "calib['cx']").expand(batch)
    cy = per_sample(calib.get("cy", (height - 1) / 2), per_camera, "calib['cy']").expand(batch)
    zero, one = torch.zeros_like(f), torch.ones_like(f)
    rows = [(f, zero, cx), (zero, f, cy), (zero, zero, one)]
    return torch.stack([torch.stack(row, -1) for row in rows], -2)


def disparity_to_points(
    disparity: torch.Tensor, image: torch.Tensor, calib: Mapping[str, CameraValue]
) -> tuple[torch.Tensor, torch.Tensor]:
    r"""Camera-frame 3D point and colour of every pixel of the left (reference) view.

    The depth is :func:`~mestereo.geometry.disparity_to_depth` with ``calib['baseline']``,
    ``calib['focal']`` and ``calib.get('doffs', 0)``; it is unprojected with Kornia's
    :func:`~kornia.geometry.depth.depth_to_3d_v2`: pixel :math:`(u, v)` goes to
    :math:`((u - c_x) Z / f, (v - c_y) Z / f, Z)`, in the unit of the baseline, x right, y down,
    z forward. Holes in the disparity (NaN, or ``d + doffs <= 0``) give NaN points;
    :func:`write_ply` skips them. Differentiable in the disparity.

    Args:
        disparity: ``(B, 1, H, W)`` float disparity in pixels.
        image: ``(B, 3, H, W)`` float RGB in [0, 1], the colours.
        calib: ``baseline``, ``focal`` (pixels) and optionally ``doffs``, ``cx``, ``cy`` (pixels;
            the image centre when absent), each a number, a 0-d tensor or ``(B,)``.

    Returns:
        ``points`` ``(B, H, W, 3)`` with the disparity's dtype, and ``colors`` ``(B, H, W, 3)`` uint8.

    Example:
        >>> calib = {"baseline": 0.1, "focal": 500.0, "cx": 1.0, "cy": 1.0}
        >>> disparity, image = torch.full((1, 1, 3, 3), 50.0), torch.rand(1, 3, 3, 3)
        >>> points, colors = disparity_to_points(disparity, image, calib)
        >>> points[0, 0, 0]
        tensor([-0.0020, -0.0020,  1.0000])
    """
    check_tensor(disparity, "disparity")
    check_shape(disparity, "disparity", "B,1,H,W")
    check_float(disparity, "disparity")
    check_tensor(image, "image")
    check_shape(image, "image", "B,3,H,W")
    check_float(image, "image")
    check_range(image, "image")
    check_same_sizes(disparity, "disparity", image, "image", (0, 2, 3))
    if "baseline" not in calib:
        raise ValueError(f"calib must hold 'baseline', got keys {sorted(calib)}")
    intrinsics = camera_matrix(calib, disparity)
    depth = disparity_to_depth(disparity, calib["baseline"], calib["focal"], calib.get("doffs", 0.0))
    points = depth_to_3d_v2(depth[:, 0], intrinsics)
    colors = (image.detach() * 255).round().to(torch.uint8).permute(0, 2, 3, 1)
    return points, colors


def write_ply(path: str | Path, points: torch.Tensor, colors: torch.Tensor | None = None, *,
              binary: bool = True, hdr_colors: torch.Tensor | None = None) -> int:
    """Write a point cloud as a PLY file (binary little-endian, or ASCII with ``binary=False``).

    Vertices are ``float x, y, z``, with colours ``uchar red, green, blue``, and with HDR colours
    ``float hdr_red, hdr_green, hdr_blue`` (linear radiance, e.g. :func:`~mestereo.hdr.radiance_map`'s).
    Rows whose point is not finite (the holes of :func:`disparity_to_points`) are skipped, since PLY
    viewers do not agree on NaN.

    Args:
        path: output file.
        points: ``(M, 3)`` (or any ``(..., 3)``, flattened) float points.
        colors: ``(M, 3)`` (or ``(..., 3)`` matching ``points``) uint8 RGB, or None.
        binary: binary little-endian (default, compact) or ASCII.
        hdr_colors: ``(M, 3)`` (or ``(..., 3)`` matching ``points``) float linear RGB, or None.

    Returns:
        the number of vertices written.

    Example:
        >>> import tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "cloud.ply")
        >>> write_ply(path, torch.tensor([[0.0, 0.0, 1.0], [float("nan"), 0.0, 1.0]]))
        1
    """
    check_tensor(points, "points")
    if points.ndim < 2 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (M, 3), got {tuple(points.shape)}")
    check_float(points, "points")
    xyz = points.detach().reshape(-1, 3).to("cpu", torch.float32).numpy()
    keep = np.isfinite(xyz).all(axis=1)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        check_tensor(colors, "colors")
        if colors.shape != points.shape:
            raise ValueError(
                f"colors must have the shape of points {tuple(points.shape)}, got {tuple(colors.shape)}"
            )
        if colors.dtype != torch.uint8:
            raise TypeError(f"colors must be uint8, got dtype {colors.dtype}")
        rgb = colors.detach().reshape(-1, 3).cpu().numpy()
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    if hdr_colors is not None:
        check_tensor(hdr_colors, "hdr_colors")
        if hdr_colors.shape != points.shape:
            raise ValueError(
                f"hdr_colors must have the shape of points {tuple(points.shape)}, got {tuple(hdr_colors.shape)}"
            )
        check_float(hdr_colors, "hdr_colors")
        radiance = hdr_colors.detach().reshape(-1, 3).to("cpu", torch.float32).numpy()
        fields += [("hdr_red", "<f4"), ("hdr_green", "<f4"), ("hdr_blue", "<f4")]
    vertices = np.empty(int(keep.sum()), dtype=fields)
    for i, axis in enumerate("xyz"):
        vertices[axis] = xyz[keep, i]
    if colors is not None:
        for i, channel in enumerate(("red", "green", "blue")):
            vertices[channel] = rgb[keep, i]
    if hdr_colors is not None:
        for i, channel in enumerate(("hdr_red", "hdr_green", "hdr_blue")):
            vertices[channel] = radiance[keep, i]

    types = {"<f4": "float", "u1": "uchar"}
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              f"element vertex {len(vertices)}"]
    header += [f"property {types[kind]} {name}" for name, kind in fields]
    header.append("end_header")
    with open(path, "wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            out.write(vertices.tobytes())
        else:
            # float64 columns hold float32 and uint8 exactly; %.9g round-trips float32.
            table = np.stack([vertices[name].astype(np.float64) for name, _ in fields], axis=1)
            formats = ["%.9g" if kind == "<f4" else "%d" for _, kind in fields]
            np.savetxt(out, table, fmt=formats)
    return len(vertices)
