"""The embedded sample: Middlebury 2014 *Motorcycle* as shipped with scikit-image, with simulated exposures.

``skimage.data.stereo_motorcycle()`` gives the left and right views (741 x 500, uint8) and the
left ground-truth disparity (``inf`` = unknown). They are a quarter of *Motorcycle-perfect*
(2964 x 2000), whose ``calib.txt`` reads::

    cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]
    cam1=[3979.911 0 1369.115; 0 3979.911 1019.507; 0 0 1]
    doffs=124.343  baseline=193.001  width=2964  height=2000  ndisp=270  vmin=23  vmax=245

so the focal length, principal points and ``doffs`` scale by 1/4 and the baseline (mm) stays.
The shipped disparities agree: all known values lie within [vmin, vmax] / 4.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import torch
from skimage import data
from torch.utils.data import Dataset

from mestereo.data.calib import scale_calib
from mestereo.data.stack import ExposureSettings, exposure_settings
from mestereo.hdr.times import times_from_evs

MOTORCYCLE_FULL_CALIB = {
    "cam0": torch.tensor([[3979.911, 0, 1244.772], [0, 3979.911, 1019.507], [0, 0, 1]], dtype=torch.float64),
    "cam1": torch.tensor([[3979.911, 0, 1369.115], [0, 3979.911, 1019.507], [0, 0, 1]], dtype=torch.float64),
    "doffs": 124.343,
    "baseline": 193.001,
    "width": 2964,
    "height": 2000,
    "ndisp": 270,
    "vmin": 23.0,
    "vmax": 245.0,
    "focal": 3979.911,
}
"""The ``calib.txt`` of Middlebury 2014 Motorcycle-perfect (full size)."""


def motorcycle_calib() -> dict:
    """Calibration of the shipped quarter-size pair (focal 994.978 px, doffs 31.086 px, baseline 193.001 mm).

    Example:
        >>> c = motorcycle_calib()
        >>> round(c["focal"], 3), round(c["doffs"], 3), c["baseline"], (c["width"], c["height"])
        (994.978, 31.086, 193.001, (741, 500))
    """
    return scale_calib(MOTORCYCLE_FULL_CALIB, 0.25)


def motorcycle_pair() -> tuple[torch.Tensor, torch.Tensor]:
    """The shipped pair ``(2, 3, 500, 741)`` float32 in [0, 1] and its disparity ``(1, 500, 741)``, NaN unknown."""
    left, right, disparity = data.stereo_motorcycle()
    pair = torch.from_numpy(np.stack([left, right])).permute(0, 3, 1, 2).float() / 255.0
    disparity = torch.from_numpy(np.where(np.isfinite(disparity), disparity, np.nan).astype(np.float32))
    return pair.contiguous(), disparity[None]


MOTORCYCLE_EXPOSURE = ExposureSettings(evs=(-2.0, 0.0, 2.0), lighting="ramp", stops=6.0, response="srgb")
"""The sample's default capture: a 6-stop ramp of light, exposed at EV -2, 0 and +2 (the demo's scene)."""


def sample_motorcycle(exposure: ExposureSettings | Mapping | None = None, seed: int = 0) -> dict:
    """The Motorcycle sample as a multi-exposure stereo item.

    Args:
        exposure: the simulated capture (:class:`~mestereo.data.stack.ExposureSettings`, or a mapping of its
            fields laid over :data:`MOTORCYCLE_EXPOSURE`): ``evs`` (``None``: the original pair alone, N = 1),
            ``lighting`` (``None`` keeps the original unchanged as the EV 0 exposure), ``stops``, ``response``,
            ``condition`` (a name of :data:`mestereo.data.conditions.CONDITIONS`, replacing those four),
            ``keep_original`` and the sensor model.
        seed: seed of the sensor-noise draw.

    Returns:
        ``{"stereo": (N, 2, 3, 500, 741), "disparity": (1, 500, 741), "calib": dict, "name": "Motorcycle",
        "evs": list, "times": (N,)}``: ``times`` are the exposure times ``2^EV`` in seconds, float64.

    Example:
        >>> item = sample_motorcycle()
        >>> item["stereo"].shape, item["disparity"].shape, item["name"]
        (torch.Size([3, 2, 3, 500, 741]), torch.Size([1, 500, 741]), 'Motorcycle')
        >>> sample_motorcycle({"condition": "window8_filmic_n5"})["evs"]
        [-3.0, -1.5, 0.0, 1.5, 3.0]
    """
    return _motorcycle_item(exposure_settings(exposure, MOTORCYCLE_EXPOSURE), seed)


def _motorcycle_item(settings: ExposureSettings, seed: int) -> dict:
    pair, disparity = motorcycle_pair()
    return {
        "stereo": settings.stack(pair, disparity, seed=seed),
        "disparity": disparity,
        "calib": motorcycle_calib(),
        "name": "Motorcycle",
        "evs": settings.exposure_values(),
        "times": times_from_evs(settings.exposure_values()),
    }


class MotorcycleSample(Dataset):
    """:func:`sample_motorcycle` as a one-item ``Dataset`` (for configs and loaders); same arguments.

    The item is built on first access and kept.

    Example:
        >>> ds = MotorcycleSample(exposure={"evs": None})
        >>> len(ds), ds[0]["stereo"].shape
        (1, torch.Size([1, 2, 3, 500, 741]))
    """

    def __init__(
        self,
        exposure: ExposureSettings | Mapping | None = None,
        seed: int = 0,
        *,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        self.settings = exposure_settings(exposure, MOTORCYCLE_EXPOSURE)
        self.seed = int(seed)
        self.transform = transform
        self._item: dict | None = None

    def __len__(self) -> int:
        return 1

    def __getitem__(self, index: int) -> dict:
        if index not in (0, -1):
            raise IndexError(f"MotorcycleSample has one item, got index {index}")
        if self._item is None:
            self._item = _motorcycle_item(self.settings, self.seed)
        item = dict(self._item)
        return self.transform(item) if self.transform else item
