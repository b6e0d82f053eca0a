"""SceneFlow FlyingThings3D: synthetic stereo frames with dense disparity, exposures simulated around each frame."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import torch
from torch.utils.data import Dataset

from mestereo.data.errors import MissingDataError, problem
from mestereo.data.images import check_same_size, read_image
from mestereo.data.pfm import read_disparity_pfm
from mestereo.data.stack import BRACKET, ExposureSettings, exposure_settings

FOCAL = 1050.0
"""Focal length in pixels of the 35 mm virtual camera used by FlyingThings3D."""
BASELINE = 1.0
"""Stereo baseline in Blender units."""
PRINCIPAL_POINT = (479.5, 269.5)


def sceneflow_calib() -> dict:
    """The FlyingThings3D camera: ``focal`` 1050 px, principal point (479.5, 269.5), baseline 1 Blender unit."""
    cx, cy = PRINCIPAL_POINT
    cam = torch.tensor([[FOCAL, 0, cx], [0, FOCAL, cy], [0, 0, 1]], dtype=torch.float64)
    return {"cam0": cam, "cam1": cam.clone(), "focal": FOCAL, "baseline": BASELINE, "doffs": 0.0,
            "width": 960, "height": 540}


class SceneFlow(Dataset):
    """FlyingThings3D frames: ``root/frames_{clean,final}pass/{TRAIN,TEST}/{A,B,C}/NNNN/{left,right}/FFFF.png``
    with the left disparity ``root/disparity/{TRAIN,TEST}/{A,B,C}/NNNN/left/FFFF.pfm``.

    The exposure bracket is simulated around each frame (:class:`~mestereo.data.stack.ExposureSettings`;
    by default the frame itself is the EV 0 exposure). Disparities are kept as stored; only
    non-finite values become NaN.

    Args:
        root: the FlyingThings3D folder (holding ``frames_cleanpass`` or ``frames_finalpass`` and ``disparity``).
        pass_: ``"clean"`` or ``"final"`` (motion blur, defocus, lighting effects).
        split: ``"train"`` or ``"test"``.
        exposure: the bracket simulated around each frame (:class:`~mestereo.data.stack.ExposureSettings`, or
            a mapping of its fields laid over :data:`~mestereo.data.stack.BRACKET`).
        subsets: which of the ``A``, ``B``, ``C`` subsets to index.
        seed: noise seed; item ``i`` uses ``seed + i``.
        transform: optional callable applied to each item dict.

    Example:
        >>> ds = SceneFlow("data/FlyingThings3D", pass_="final", split="test")  # doctest: +SKIP
        >>> ds[0]["name"]  # doctest: +SKIP
        'TEST/A/0000/0006'
    """

    def __init__(
        self,
        root: str | Path,
        pass_: str = "clean",
        split: str = "train",
        exposure: ExposureSettings | Mapping | None = None,
        *,
        subsets: Sequence[str] = ("A", "B", "C"),
        seed: int = 0,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        if pass_ not in ("clean", "final"):
            raise ValueError(f"pass_ must be 'clean' or 'final', got {pass_!r}")
        if split not in ("train", "test"):
            raise ValueError(f"split must be 'train' or 'test', got {split!r}")
        self.settings = exposure_settings(exposure, BRACKET)
        self.root = Path(root).expanduser()
        self.seed = int(seed)
        self.transform = transform
        frames = self.root / f"frames_{pass_}pass" / split.upper()
        if not frames.is_dir():
            raise MissingDataError(problem(frames, "missing FlyingThings3D frames folder"))
        self.frames = sorted(
            path for subset in subsets for path in (frames / subset).glob("*/left/*.png")
        )
        if not self.frames:
            raise MissingDataError(problem(frames, f"no frames in {'/'.join(subsets)}/NNNN/left/*.png"))
        self.split = split.upper()

    def __len__(self) -> int:
        return len(self.frames)

    def paths(self, index: int) -> tuple[Path, Path, Path]:
        """Left image, right image and left disparity of frame ``index``."""
        left = self.frames[index]
        sequence, subset = left.parent.parent, left.parent.parent.parent
        right = sequence / "right" / left.name
        disparity = (self.root / "disparity" / self.split / subset.name / sequence.name / "left"
                     / f"{left.stem}.pfm")
        return left, right, disparity

    def __getitem__(self, index: int) -> dict:
        left, right, disparity_path = self.paths(index)
        views = [read_image(left), read_image(right)]
        check_same_size(views, [left, right])
        disparity = read_disparity_pfm(disparity_path, tuple(views[0].shape[-2:]))
        pair = torch.stack(views)
        calib = sceneflow_calib()
        calib["height"], calib["width"] = pair.shape[-2:]
        item = {
            "stereo": self.settings.stack(pair, disparity, seed=self.seed + index),
            "disparity": disparity,
            "calib": calib,
            "name": f"{self.split}/{left.parent.parent.parent.name}/{left.parent.parent.name}/{left.stem}",
        }
        return self.transform(item) if self.transform else item
