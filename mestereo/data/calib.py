"""Middlebury ``calib.txt`` files: parsing, the fields depth needs, and rescaling with the images.

A Middlebury 2014 ``calib.txt`` holds ``key=value`` lines::

    cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]
    cam1=[3979.911 0 1369.115; 0 3979.911 1019.507; 0 0 1]
    doffs=124.343
    baseline=193.001
    width=2964
    height=2000
    ndisp=270
    isint=0
    vmin=23
    vmax=245
    dyavg=0
    dymax=0

``cam0``/``cam1`` are the intrinsics (pixels), ``doffs`` the x-difference of the principal points,
``baseline`` in mm; depth is ``baseline * f / (d + doffs)``. Parsed calibrations also carry
``focal`` (``cam0[0, 0]``) so that every data set gives ``baseline``, ``focal`` and ``doffs``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path

import torch

from mestereo.data.errors import DataFileError, MissingDataError, problem

DEPTH_FIELDS = ("baseline", "focal", "doffs")
_INTEGER_FIELDS = ("width", "height", "ndisp", "isint")


def _matrix(text: str) -> torch.Tensor:
    rows = [row.split() for row in text.strip().strip("[]").split(";")]
    values = [[float(v) for v in row] for row in rows]
    if len(values) != 3 or any(len(row) != 3 for row in values):
        raise ValueError("not a 3x3 matrix")
    return torch.tensor(values, dtype=torch.float64)


def parse_calib(text: str, path: str | Path = "calib.txt") -> dict:
    """Parse the text of a ``calib.txt``; ``path`` only names the file in errors.

    Matrices become ``(3, 3)`` float64 tensors, ``width``/``height``/``ndisp``/``isint`` ints and
    every other value a float. A ``focal=`` line may stand in for ``cam0``; the principal point is then
    unknown (no ``cam0`` is made up), and the geometry takes the image centre. ``width`` and ``height``
    must be positive.

    Example:
        >>> c = parse_calib("cam0=[1000 0 320; 0 1000 240; 0 0 1]\\ndoffs=12.5\\nbaseline=160\\nwidth=640")
        >>> c["focal"], c["doffs"], c["baseline"], c["width"]
        (1000.0, 12.5, 160.0, 640)
    """
    calib: dict = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise DataFileError(problem(path, f"line {number} is not key=value: {line!r}"))
        try:
            if value.startswith("["):
                calib[key] = _matrix(value)
            elif key in _INTEGER_FIELDS:
                calib[key] = int(round(float(value)))
            else:
                calib[key] = float(value)
        except (ValueError, OverflowError):  # not a number, or an infinite one where an integer is due
            raise DataFileError(problem(path, f"line {number}: bad value for {key}: {value!r}")) from None
        if key in ("width", "height") and calib[key] < 1:
            raise DataFileError(problem(path, f"line {number}: {key} must be a positive number of pixels, "
                                              f"got {value!r}"))
    if "cam0" in calib:
        calib.setdefault("focal", float(calib["cam0"][0, 0]))
    return calib


def read_calib(path: str | Path, required: tuple[str, ...] = DEPTH_FIELDS) -> dict:
    """Read and parse a ``calib.txt``; every name in ``required`` must be present.

    Raises:
        MissingDataError: no such file.
        DataFileError: a malformed line, or required fields missing (all of them are named).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise MissingDataError(problem(path, "missing calibration file")) from None
    except OSError as err:
        raise DataFileError(problem(path, f"cannot read calibration file ({err.strerror})")) from None
    calib = parse_calib(text, path)
    missing = [name for name in required if name not in calib]
    if missing:
        raise DataFileError(
            problem(path, f"calibration lacks {', '.join(missing)} (needs {', '.join(required)}; "
                          "focal comes from cam0)")
        )
    check_calib(calib, path)
    return calib


def check_calib(calib: Mapping, path: str | Path = "calib") -> None:
    """A calibration that gives a depth: every value finite, ``baseline`` and ``focal`` positive, and
    ``doffs`` not so negative that ``d + doffs <= 0`` for every disparity up to ``ndisp``.

    Raises:
        DataFileError: naming ``path`` and the field.

    Example:
        >>> check_calib({"baseline": 160.0, "focal": 1000.0, "doffs": 12.5})
        >>> check_calib({"baseline": -160.0, "focal": 1000.0, "doffs": 12.5}, "calib.txt")
        Traceback (most recent call last):
          ...
        mestereo.data.errors.DataFileError: calib.txt: baseline must be positive, got -160.0
    """
    for key, value in calib.items():
        finite = bool(torch.isfinite(value).all()) if isinstance(value, torch.Tensor) else (
            not isinstance(value, int | float) or math.isfinite(value))
        if not finite:
            raise DataFileError(problem(path, f"{key} must be finite, got {value}"))
    for key in ("baseline", "focal"):
        if key in calib and not calib[key] > 0:
            raise DataFileError(problem(path, f"{key} must be positive, got {calib[key]}"))
    if "doffs" in calib and calib.get("ndisp") and calib["doffs"] + calib["ndisp"] <= 0:
        raise DataFileError(problem(path, f"doffs={calib['doffs']} makes d + doffs <= 0 for every disparity "
                                          f"up to ndisp={calib['ndisp']}: no depth would be positive"))


def check_depth_range(disparity: torch.Tensor, calib: Mapping, where: str = "calib") -> None:
    """Some pixel of ``disparity`` must give a positive depth: ``d + doffs > 0`` somewhere.

    Raises:
        ValueError: naming ``where`` and ``doffs``.

    Example:
        >>> check_depth_range(torch.tensor([[[3.0, 9.0]]]), {"doffs": -5.0})
        >>> check_depth_range(torch.tensor([[[3.0, 9.0]]]), {"doffs": -50.0})
        Traceback (most recent call last):
          ...
        ValueError: calib: doffs=-50.0 makes d + doffs <= 0 at every pixel (disparities up to 9 px): no positive depth
    """
    known = disparity[torch.isfinite(disparity)]
    if known.numel() and not bool((known + float(calib["doffs"]) > 0).any()):
        raise ValueError(problem(where, f"doffs={calib['doffs']} makes d + doffs <= 0 at every pixel "
                                        f"(disparities up to {float(known.max()):.3g} px): no positive depth"))


def scale_calib(calib: Mapping, factor: float) -> dict:
    """The calibration of the images resized by ``factor`` (e.g. 0.25 for quarter size).

    Focal lengths, principal points and ``doffs`` scale with the images (the convention of the
    Middlebury quarter/half-size files); the baseline stays. Disparity bounds stay conservative:
    ``vmin`` rounds down, ``ndisp`` and ``vmax`` round up; ``width``/``height`` round down.

    Example:
        >>> scale_calib({"focal": 4000.0, "doffs": 124.0, "baseline": 193.0, "ndisp": 270}, 0.25)
        {'focal': 1000.0, 'doffs': 31.0, 'baseline': 193.0, 'ndisp': 68}
    """
    if not factor > 0:
        raise ValueError(f"factor must be positive, got {factor}")
    out = {}
    for key, value in calib.items():
        if key in ("cam0", "cam1"):
            value = value.clone()
            value[:2] *= factor
        elif key in ("focal", "doffs", "dyavg", "dymax"):
            value = value * factor
        elif key == "ndisp":
            value = int(math.ceil(value * factor - 1e-9))
        elif key == "vmax":
            value = float(math.ceil(value * factor - 1e-9))
        elif key == "vmin":
            value = float(math.floor(value * factor + 1e-9))
        elif key in ("width", "height"):
            value = int(math.floor(value * factor + 1e-9))
        out[key] = value
    return out


def fit_calib(calib: Mapping, size: tuple[int, int], path: str | Path = "calib") -> dict:
    """The calibration of images of ``size`` ``(H, W)``: ``calib`` itself when it names no ``width`` and
    ``height`` or the same ones; scaled with :func:`scale_calib` (focal, principal points, ``doffs``)
    when the images are the calibrated ones resized by one factor, with a one-line note in the log.

    Raises:
        DataFileError: the sizes differ in their aspect ratio (cropped images): no scaling fits.

    Example:
        >>> c = {"focal": 1000.0, "doffs": 20.0, "baseline": 160.0, "width": 640, "height": 480}
        >>> fit_calib(c, (240, 320))
        {'focal': 500.0, 'doffs': 10.0, 'baseline': 160.0, 'width': 320, 'height': 240}
    """
    if not calib or "width" not in calib or "height" not in calib:
        return dict(calib)
    height, width = (int(s) for s in size)
    if (calib["width"], calib["height"]) == (width, height):
        return dict(calib)
    factor = width / calib["width"]
    if abs(calib["height"] * factor - height) > 1.0:  # more than rounding: another crop, not a resize
        raise DataFileError(problem(path, f"calibrated for {calib['width']}x{calib['height']} images, but the "
                                          f"images are {width}x{height}, another aspect ratio: give the "
                                          "calibration of these images"))
    logging.getLogger(__name__).warning(
        "%s: calibrated for %dx%d images, scaled by %.4g to the %dx%d images (focal, cx, cy, doffs)",
        path, calib["width"], calib["height"], factor, width, height)
    return {**scale_calib(calib, factor), "width": width, "height": height}
