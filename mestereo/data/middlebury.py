"""Middlebury stereo data sets: 2014 (one exposure, simulated brackets) and 2005/2006 (real exposures).

Items are dicts: ``stereo`` ``(N, 2, 3, H, W)`` float32 in [0, 1] darkest first, ``disparity``
``(1, H, W)`` (left view, pixels, NaN unknown), ``calib`` (at least ``baseline`` in mm, ``focal``
and ``doffs`` in pixels, so that depth = baseline * focal / (disparity + doffs)) and ``name``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import torch
import torch.nn.functional as F
from torch.utils.data import Dataset

from mestereo.data.calib import read_calib, scale_calib
from mestereo.data.errors import DataFileError, MissingDataError, problem, require_file
from mestereo.data.images import check_same_size, read_disparity_png, read_image
from mestereo.data.pfm import read_disparity_pfm
from mestereo.data.stack import BRACKET, ExposureSettings, exposure_settings


def scene_folders(root: str | Path, marker: str, description: str) -> list[Path]:
    """``root`` itself if it holds ``marker``, else its sub-folders that do, sorted by name."""
    root = Path(root).expanduser()
    if not root.is_dir():
        raise MissingDataError(problem(root, "missing data folder"))
    if (root / marker).is_file():
        return [root]
    scenes = sorted(p for p in root.iterdir() if p.is_dir() and (p / marker).is_file())
    if not scenes:
        raise MissingDataError(problem(root, f"no {description} scene (no folder here holds {marker})"))
    return scenes


class Middlebury2014(Dataset):
    """Middlebury 2014 scenes with an exposure bracket simulated around each original pair.

    Layout: ``root/<Scene>/{im0.png, im1.png, im1E.png, im1L.png, disp0.pfm, calib.txt}`` (as unzipped
    from the Middlebury site), or ``root`` itself one such scene folder. ``disp0.pfm`` holds ``inf``
    for unknown pixels (NaN in the item).

    Args:
        root: the folder of scenes, or one scene.
        exposure: the bracket simulated around the pair (:class:`~mestereo.data.stack.ExposureSettings`, or a
            mapping of its fields laid over :data:`~mestereo.data.stack.BRACKET`: EV -2, 0, +2 with the original
            pair kept as EV 0); ``{"evs": None}`` gives the original pair alone.
        right_image: ``"im1"``, ``"im1E"`` (right view under a different exposure) or ``"im1L"``
            (different lighting).
        seed: noise seed; item ``i`` uses ``seed + i``.
        downsample: integer factor to shrink everything by (2 = half, 4 = quarter size): images by
            area averaging, disparity by taking the centre pixel of each block (no blending across
            depth edges) divided by the factor, and the calibration as in :func:`~mestereo.data.calib.scale_calib`.
        require_disparity: a scene without ``disp0.pfm`` is an error (``False``: all-NaN disparity).
        transform: optional callable applied to each item dict.

    Example:
        >>> ds = Middlebury2014("data/middlebury2014")  # doctest: +SKIP
        >>> ds[0]["stereo"].shape  # doctest: +SKIP
        torch.Size([3, 2, 3, 1988, 2964])
    """

    RIGHT_IMAGES = ("im1", "im1E", "im1L")

    def __init__(
        self,
        root: str | Path,
        exposure: ExposureSettings | Mapping | None = None,
        *,
        right_image: str = "im1",
        seed: int = 0,
        downsample: int = 1,
        require_disparity: bool = True,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        if right_image not in self.RIGHT_IMAGES:
            raise ValueError(f"right_image must be one of {self.RIGHT_IMAGES}, got {right_image!r}")
        if int(downsample) != downsample or downsample < 1:
            raise ValueError(f"downsample must be a positive integer, got {downsample}")
        self.settings = exposure_settings(exposure, BRACKET)
        self.right_image = right_image
        self.seed = int(seed)
        self.downsample = int(downsample)
        self.require_disparity = require_disparity
        self.transform = transform
        self.scenes = scene_folders(root, "im0.png", "Middlebury 2014")
        for scene in self.scenes:
            require_file(scene / f"{right_image}.png", "right image")
            require_file(scene / "calib.txt", "calibration file")
            if require_disparity:
                require_file(scene / "disp0.pfm", "ground-truth disparity")

    def __len__(self) -> int:
        return len(self.scenes)

    def _disparity(self, scene: Path, height: int, width: int) -> torch.Tensor:
        path = scene / "disp0.pfm"
        if not path.is_file() and not self.require_disparity:
            return torch.full((1, height, width), float("nan"))
        return read_disparity_pfm(path, (height, width))

    def __getitem__(self, index: int) -> dict:
        scene = self.scenes[index]
        paths = [scene / "im0.png", scene / f"{self.right_image}.png"]
        views = [read_image(p) for p in paths]
        check_same_size(views, paths)
        height, width = views[0].shape[-2:]
        calib = read_calib(scene / "calib.txt")
        for key, size in (("width", width), ("height", height)):
            if key in calib and calib[key] != size:
                raise DataFileError(problem(scene / "calib.txt", f"{key}={calib[key]} but {paths[0].name} "
                                                                 f"is {width}x{height}"))
        pair = torch.stack(views)
        disparity = self._disparity(scene, height, width)
        if self.downsample > 1:
            k = self.downsample
            pair = F.avg_pool2d(pair, k)
            disparity = disparity[:, k // 2 :: k, k // 2 :: k][:, : height // k, : width // k] / k
            calib = scale_calib(calib, 1.0 / k)
        item = {
            "stereo": self.settings.stack(pair, disparity, seed=self.seed + index),
            "disparity": disparity,
            "calib": calib,
            "name": scene.name,
            "evs": self.settings.exposure_values(),
        }
        return self.transform(item) if self.transform else item


class _IlluminationExposureSet(Dataset):
    """The Middlebury 2005/2006 layout, with its real exposures (shared by both years)."""

    YEAR = ""
    FOCAL_FULL_SIZE = 3740.0
    """Focal length of the full-size images in pixels."""
    BASELINE = 160.0
    """Baseline in mm."""
    SIZES = {"full": 1, "half": 2, "third": 3}
    HEIGHTS = {1110: 1, 555: 2, 370: 3}

    def __init__(
        self,
        root: str | Path,
        illumination: int = 1,
        exposures: Sequence[int] = (0, 1, 2),
        scale: str | int = "auto",
        *,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        if illumination not in (1, 2, 3):
            raise ValueError(f"illumination must be 1, 2 or 3, got {illumination!r}")
        exposures = [int(e) for e in exposures]
        if not exposures or any(e not in (0, 1, 2) for e in exposures) or len(set(exposures)) != len(exposures):
            raise ValueError(f"exposures must be distinct values among 0, 1, 2, got {exposures}")
        if scale != "auto" and scale not in self.SIZES and scale not in self.SIZES.values():
            raise ValueError(f"scale must be 'auto', one of {sorted(self.SIZES)} or 1, 2, 3; got {scale!r}")
        self.illumination = illumination
        self.exposures = exposures
        self.scale = scale
        self.transform = transform
        self.scenes = scene_folders(root, "disp1.png", f"Middlebury {self.YEAR}")
        for scene in self.scenes:
            require_file(scene / "dmin.txt", "dmin.txt (disparity offset)")
            for exposure in exposures:
                for view in ("view1.png", "view5.png"):
                    require_file(self._view(scene, exposure, view), "view")

    def __len__(self) -> int:
        return len(self.scenes)

    def _view(self, scene: Path, exposure: int, view: str) -> Path:
        return scene / f"Illum{self.illumination}" / f"Exp{exposure}" / view

    def _factor(self, height: int, path: Path) -> int:
        if self.scale == "auto":
            if height not in self.HEIGHTS:
                raise DataFileError(problem(path, f"height {height} is not full (1110), half (555) or third "
                                                  "(370) size; pass scale explicitly"))
            return self.HEIGHTS[height]
        return self.SIZES.get(self.scale, self.scale)

    @staticmethod
    def _dmin(path: Path) -> float:
        text = path.read_text(encoding="utf-8", errors="replace").split()
        try:
            (value,) = text
            return float(value)
        except ValueError:
            raise DataFileError(problem(path, f"expected one number, got {' '.join(text)[:40]!r}")) from None

    def __getitem__(self, index: int) -> dict:
        scene = self.scenes[index]
        paths = [self._view(scene, e, v) for e in self.exposures for v in ("view1.png", "view5.png")]
        views = [read_image(p) for p in paths]
        check_same_size(views, paths)
        height, width = views[0].shape[-2:]
        factor = self._factor(height, paths[0])
        disparity = read_disparity_png(scene / "disp1.png", factor)
        if tuple(disparity.shape[-2:]) != (height, width):
            h, w = disparity.shape[-2:]
            raise DataFileError(problem(scene / "disp1.png", f"size {w}x{h} differs from the {width}x{height} views"))
        stack = torch.stack(views).unflatten(0, (len(self.exposures), 2))
        stack = stack[torch.argsort(stack[:, 0].mean(dim=(1, 2, 3)))]  # darkest first, whatever the folder order
        item = {
            "stereo": stack,
            "disparity": disparity,
            "calib": {
                "baseline": self.BASELINE,
                "focal": self.FOCAL_FULL_SIZE / factor,
                "doffs": self._dmin(scene / "dmin.txt") / factor,
                "width": width,
                "height": height,
            },
            "name": scene.name,
        }
        return self.transform(item) if self.transform else item


class Middlebury2006(_IlluminationExposureSet):
    """Middlebury 2006 scenes with their real exposures (three illuminations x three exposures).

    Layout (as downloaded, one size): ``root/<Scene>/{disp1.png, dmin.txt,
    Illum{1,2,3}/Exp{0,1,2}/{view1.png, view5.png}}``, or ``root`` itself one scene folder. Scenes are
    the folders that hold ``disp1.png``. Views 1 and 5 are the left and right image; the N chosen
    exposures of one illumination make the stack, sorted darkest first by their mean brightness.

    Disparities: ``disp1.png`` stores ``factor * d`` with ``factor`` 1, 2, 3 for the full, half and
    third size (``0`` = unknown, NaN in the item); ``scale="auto"`` tells the size from the image
    height (1110, 555, 370). Calibration: focal length 3740 px at full size, baseline 160 mm, and
    ``doffs = dmin`` from ``dmin.txt`` (read, like the PNG values, in full-size pixels); focal
    and ``doffs`` are divided by ``factor``.

    Args:
        root: the folder of scenes, or one scene.
        illumination: 1, 2 or 3.
        exposures: which of ``Exp0``, ``Exp1``, ``Exp2`` to stack.
        scale: ``"auto"``, ``"full"``, ``"half"``, ``"third"`` (or 1, 2, 3).
        transform: optional callable applied to each item dict.

    Example:
        >>> ds = Middlebury2006("data/middlebury2006/ThirdSize", illumination=2)  # doctest: +SKIP
        >>> ds[0]["stereo"].shape  # doctest: +SKIP
        torch.Size([3, 2, 3, 370, 413])
    """

    YEAR = "2006"


class Middlebury2005(_IlluminationExposureSet):
    """Middlebury 2005 scenes with their real exposures: the layout, scales and calibration of
    :class:`Middlebury2006` (scenes without ``disp1.png``, e.g. Computer, Drumsticks, Dwarves, are left out).

    Example:
        >>> ds = Middlebury2005("data/middlebury2005/ThirdSize")  # doctest: +SKIP
        >>> [ds[i]["name"] for i in range(len(ds))]  # doctest: +SKIP
        ['Art', 'Books', 'Dolls', 'Laundry', 'Moebius', 'Reindeer']
    """

    YEAR = "2005"
