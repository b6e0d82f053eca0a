"""Rectified grey stereo pairs from an OAK-D camera, without ground truth (the ``stereodemo`` sample layout).

Folder layout::

    root/
      corridor_left.png   corridor_right.png     <- one rectified pair per name, 8-bit grey
      toy_left.png        toy_right.png
      stereodemo_calibration.json                 <- optional: the rig's calibration

``stereodemo_calibration.json`` holds the image size it was made for (``width``, ``height``), the
rectified focal lengths ``fx``, ``fy`` and principal points ``cx0`` (left), ``cx1`` (right),
``cy`` in pixels, ``baseline_meters``, and a ``depth_range`` in metres. An item's ``calib`` gives
``focal`` = ``fx``, ``doffs`` = ``cx1 - cx0`` and ``baseline`` in millimetres (the unit of the
Middlebury files, so depth comes out in mm), scaled to the image's own size when it differs from
the calibrated one, and keeps ``width``, ``height`` and ``depth_range``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import torch
from torch.utils.data import Dataset

from mestereo.data.errors import DataFileError, MissingDataError, problem
from mestereo.data.images import check_same_size, read_image

CALIBRATION_FILE = "stereodemo_calibration.json"
#: Fields of the calibration file that the reader needs.
CALIBRATION_FIELDS = ("width", "height", "fx", "cx0", "cx1", "baseline_meters")


def read_oakd_calibration(path: str | Path) -> dict:
    """The calibration file as ``{"focal", "doffs", "baseline" (mm), "width", "height", "depth_range"}``.

    Raises:
        MissingDataError: no such file.
        DataFileError: not JSON, or a needed field is missing or not a number.

    Example:
        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), CALIBRATION_FILE)
        >>> _ = open(f, "w").write('{"width": 640, "height": 480, "baseline_meters": 0.075, "fx": 451.0, '
        ...                        '"fy": 451.0, "cx0": 299.0, "cx1": 299.0, "cy": 255.2, "depth_range": [1, 5]}')
        >>> read_oakd_calibration(f)
        {'focal': 451.0, 'doffs': 0.0, 'baseline': 75.0, 'width': 640, 'height': 480, 'depth_range': [1.0, 5.0]}
    """
    path = Path(path)
    if not path.is_file():
        raise MissingDataError(problem(path, "missing calibration file"))
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DataFileError(problem(path, f"not a JSON calibration ({err})")) from None
    missing = [k for k in CALIBRATION_FIELDS if not isinstance(raw, dict) or k not in raw]
    if missing:
        raise DataFileError(problem(path, f"calibration lacks {', '.join(missing)}"))
    try:
        values = {k: float(raw[k]) for k in CALIBRATION_FIELDS}
    except (TypeError, ValueError):
        fields = ", ".join(CALIBRATION_FIELDS)
        raise DataFileError(problem(path, f"calibration fields {fields} must be numbers")) from None
    calib = {
        "focal": values["fx"],
        "doffs": values["cx1"] - values["cx0"],
        "baseline": values["baseline_meters"] * 1000.0,
        "width": int(values["width"]),
        "height": int(values["height"]),
    }
    if "depth_range" in raw:
        calib["depth_range"] = [float(v) for v in raw["depth_range"]]
    return calib


def fit_calibration(calib: dict, width: int, height: int, where: Path) -> dict:
    """``calib`` for images ``width`` x ``height``: focal and doffs scaled by the width ratio (same aspect)."""
    factor = width / calib["width"]
    if abs(height / calib["height"] / factor - 1) > 0.01:
        raise DataFileError(problem(where, f"images of {width}x{height} do not have the aspect of the calibrated "
                                           f"{calib['width']}x{calib['height']}"))
    if factor == 1:
        return dict(calib)
    return {**calib, "focal": calib["focal"] * factor, "doffs": calib["doffs"] * factor, "width": width,
            "height": height}


class OakDPairs(Dataset):
    """Rectified single-exposure pairs ``<name>_left.png`` / ``<name>_right.png`` (see the module notes).

    Items: ``{"stereo": (1, 2, 3, H, W), "calib": dict or {}, "name": str}`` in name order; grey
    images are repeated over the three channels; no ``disparity`` (there is no ground truth).

    Args:
        root: the folder holding the pairs (and the calibration file).
        calib: a calibration file; by default ``root/stereodemo_calibration.json`` when present,
            else every item's ``calib`` is ``{}``.
        transform: optional callable applied to each item dict.

    Raises:
        ValueError: (``DataFileError``, one line naming the file) for a missing folder, a folder
            without pairs, a left image without its right one, a bad calibration file.

    Example:
        >>> pairs = OakDPairs("stereodemo/datasets/oak-d")  # doctest: +SKIP
        >>> pairs[0]["stereo"].shape, pairs[0]["calib"]["baseline"]  # doctest: +SKIP
        (torch.Size([1, 2, 3, 480, 640]), 75.0)
    """

    def __init__(
        self,
        root: str | Path,
        calib: str | Path | None = None,
        *,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        self.root = Path(root).expanduser()
        self.transform = transform
        if not self.root.is_dir():
            raise MissingDataError(problem(self.root, "missing folder"))
        lefts = sorted(self.root.glob("*_left.png"))
        if not lefts:
            raise DataFileError(problem(self.root, "empty folder: no <name>_left.png / <name>_right.png pairs"))
        self.pairs = []
        for left in lefts:
            right = left.with_name(left.name[: -len("_left.png")] + "_right.png")
            if not right.is_file():
                raise MissingDataError(problem(right, f"missing right image of {left.name}"))
            self.pairs.append((left.name[: -len("_left.png")], left, right))
        default = self.root / CALIBRATION_FILE
        path = Path(calib) if calib is not None else (default if default.is_file() else None)
        self.calib = read_oakd_calibration(path) if path is not None else None
        self.calib_path = path

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, index: int) -> dict:
        name, left, right = self.pairs[index]
        images = [read_image(left), read_image(right)]
        check_same_size(images, [left, right])
        height, width = images[0].shape[-2:]
        calib = {} if self.calib is None else fit_calibration(self.calib, width, height, self.calib_path)
        item = {"stereo": torch.stack(images)[None], "calib": calib, "name": name}
        return self.transform(item) if self.transform else item
