"""The user's own multi-exposure stereo captures, for inference.

Folder layout (one scene)::

    root/
      left/    0_ev-2.png  1_ev0.png  2_ev+2.png   <- left view, one file per exposure
      right/   0_ev-2.png  1_ev0.png  2_ev+2.png   <- right view, same number of files
      calib.txt                                    <- optional, Middlebury format

Files are paired in name order, and name order is the exposure order: name them so that sorting
puts the darkest exposure first (zero-pad numbers: ``02`` sorts before ``10``, ``2`` does not).

Several scenes: ``root/<scene>/left``, ``root/<scene>/right`` (and ``root/<scene>/calib.txt``, else a
``root/calib.txt`` shared by all, as a sequence of one rig has), one item per scene in name order; a scene
folder with only one of the two views is an error, not skipped. Hidden files (``.*``) are not images. Or
give the files explicitly:
``StereoFolder(left=[...], right=[...], calib="calib.txt")``.

``calib.txt`` follows the Middlebury 2014 format (``cam0=[f 0 cx; 0 f cy; 0 0 1]``, ``doffs=``,
``baseline=``; a ``focal=`` line may replace ``cam0``) and must give the focal length, ``doffs`` and
``baseline``; without one the item's ``calib`` is ``{}`` (disparity only, no depth).

Exposure times (for the radiance map, :mod:`mestereo.hdr`): from the left images' EXIF
(``ExposureTime``, ``FNumber``, ``ISOSpeedRatings``), else from an ``exposures.txt`` in ``left/`` or
beside it (one ``seconds`` or ``name seconds`` per line, ``1/250`` allowed).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import torch
from torch.utils.data import Dataset

from mestereo.data.calib import DEPTH_FIELDS, check_calib, fit_calib, read_calib
from mestereo.data.errors import DataFileError, MissingDataError, problem
from mestereo.data.images import IMAGE_EXTENSIONS, check_same_size, read_image
from mestereo.hdr.times import capture_times


def _images_in(folder: Path) -> list[Path]:
    # hidden files are not exposures (macOS writes ._<name> beside every file on some volumes)
    files = sorted(p for p in folder.iterdir()
                   if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS and not p.name.startswith("."))
    if not files:
        raise DataFileError(problem(folder, f"empty folder (no {'/'.join(IMAGE_EXTENSIONS)} images)"))
    return files


def _calibration(calib: str | Path | Mapping | None) -> dict:
    """A parsed calibration with focal, doffs and baseline, or ``{}`` for none."""
    if calib is None:
        return {}
    if isinstance(calib, Mapping):
        missing = [k for k in DEPTH_FIELDS if k not in calib]
        if missing:
            raise ValueError(f"calib lacks {', '.join(missing)} (needs {', '.join(DEPTH_FIELDS)})")
        check_calib(calib)
        return dict(calib)
    return read_calib(calib)


class StereoFolder(Dataset):
    """Multi-exposure stereo images from a folder (see the module notes) or from explicit file lists.

    Items: ``{"stereo": (N, 2, 3, H, W), "calib": dict or {}, "name": str}`` (no ``disparity``:
    there is no ground truth), and ``"times"`` ``(N,)`` float64 when the left images' EXIF or an
    ``exposures.txt`` gives their exposure times (:func:`~mestereo.hdr.capture_times`).

    Args:
        root: a scene folder with ``left/`` and ``right/``, or a folder of such scene folders.
        left, right: explicit lists of the left and right image files, darkest exposure first
            (instead of ``root``).
        calib: a ``calib.txt`` path or an already parsed calibration dict; by default
            ``calib.txt`` next to ``left/`` and ``right/`` when present.
        transform: optional callable applied to each item dict.

    Raises:
        ValueError: (``DataFileError``, one line naming the file) for a missing or empty folder,
            an unreadable image, differing image sizes or numbers of images, a calibration lacking
            focal length, doffs or baseline.

    Example:
        >>> ds = StereoFolder("captures/garden")  # doctest: +SKIP
        >>> ds[0]["stereo"].shape  # doctest: +SKIP
        torch.Size([3, 2, 3, 1242, 2208])
    """

    def __init__(
        self,
        root: str | Path | None = None,
        left: Sequence[str | Path] | None = None,
        right: Sequence[str | Path] | None = None,
        calib: str | Path | Mapping | None = None,
        *,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        self.transform = transform
        if left is not None or right is not None:
            self.scenes = [self._explicit(left, right, calib)]
        elif root is not None:
            self.scenes = self._scan(Path(root).expanduser(), calib)
        else:
            raise ValueError("StereoFolder needs a root folder or explicit left and right image lists")

    @staticmethod
    def _pair_lists(left: list[Path], right: list[Path], where: Path | str) -> None:
        if len(left) != len(right):
            raise DataFileError(problem(where, f"{len(left)} left images but {len(right)} right images"))

    def _explicit(self, left, right, calib) -> dict:
        for name, files in (("left", left), ("right", right)):
            if isinstance(files, str | Path):  # a string is a sequence too: it would be read letter by letter
                raise ValueError(f"{name} must be a list of image files, got the single path {str(files)!r} "
                                 f"(write {name}=[{files}] for one exposure)")
        if left is None or right is None or len(left) == 0 or len(right) == 0:
            raise ValueError("StereoFolder needs both left and right image lists, each non-empty")
        left, right = [Path(p).expanduser() for p in left], [Path(p).expanduser() for p in right]
        self._pair_lists(left, right, left[0].parent)
        for path in left + right:
            if not path.is_file():
                raise MissingDataError(problem(path, "missing image file"))
        names = {p.parent.name for p in left}
        name = names.pop() if len(names) == 1 else left[0].stem
        return {"left": left, "right": right, "calib": _calibration(calib), "name": name,
                "calib_file": calib if isinstance(calib, str | Path) else "calib"}

    def _scan(self, root: Path, calib) -> list[dict]:
        if root.is_file():
            raise DataFileError(problem(root, "a file, not a folder: give the folder that holds left/ and right/"))
        if not root.is_dir():
            raise MissingDataError(problem(root, "missing folder"))
        if (root / "left").is_dir() or (root / "right").is_dir():
            folders = [root]
        else:  # a folder of scenes (or frames); one with only one of the two views is an error below
            views = ("left", "right")
            folders = sorted(p for p in root.iterdir() if p.is_dir() and any((p / v).is_dir() for v in views))
            if not folders:
                if any(p.suffix.lower() in IMAGE_EXTENSIONS for p in root.iterdir()):
                    raise DataFileError(problem(root, "holds images but no left/ and right/ folders: give the "
                                                      "folder that holds both"))
                raise DataFileError(problem(root, "empty folder: expected left/ and right/ image folders "
                                                  "(or one such pair per scene folder)"))
        scenes = []
        for folder in folders:
            if not (folder / "right").is_dir():
                raise MissingDataError(problem(folder / "right", "missing folder of right images"))
            if not (folder / "left").is_dir():
                raise MissingDataError(problem(folder / "left", "missing folder of left images"))
            left, right = _images_in(folder / "left"), _images_in(folder / "right")
            self._pair_lists(left, right, folder)
            calib_file: str | Path | Mapping | None = calib
            if calib is None:  # the scene's own calib.txt, else one beside the scenes (a sequence of one rig)
                calib_file = next((f for f in (folder / "calib.txt", root / "calib.txt") if f.is_file()), None)
            scenes.append({"left": left, "right": right, "calib": _calibration(calib_file), "name": folder.name,
                           "calib_file": calib_file if isinstance(calib_file, str | Path) else "calib"})
        return scenes

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, index: int) -> dict:
        scene = self.scenes[index]
        paths = [p for pair in zip(scene["left"], scene["right"]) for p in pair]
        images = [read_image(p) for p in paths]
        check_same_size(images, paths)
        item = {
            "stereo": torch.stack(images).unflatten(0, (len(scene["left"]), 2)),
            "calib": fit_calib(scene["calib"], images[0].shape[-2:], scene["calib_file"]),
            "name": scene["name"],
        }
        times = capture_times(scene["left"])
        if times is not None:
            item["times"] = times
        return self.transform(item) if self.transform else item
