"""OpenCV semi-global block matching as a stereo backend: pair ``(B, 2, 3, H, W)`` -> ``(B, 1, H, W)``."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from mestereo._checks import check_float, check_range, check_shape, check_tensor
from mestereo.stereo.holes import check_count, check_window, fill_hint_holes

#: ``mode`` names -> OpenCV's ``StereoSGBM`` modes.
MODES = {
    "sgbm": "STEREO_SGBM_MODE_SGBM",  # 5 directions, one pass
    "hh": "STEREO_SGBM_MODE_HH",  # full 8 directions, two passes, O(H W D) memory
    "3way": "STEREO_SGBM_MODE_SGBM_3WAY",  # 3 directions per pass, parallel, the fastest
    "hh4": "STEREO_SGBM_MODE_HH4",  # 4 directions
}


def _cv2():
    try:
        import cv2
    except ImportError as err:
        raise ImportError(
            "mestereo.stereo.SGBMStereo needs OpenCV; install the cv extra: pip install \"mestereo[cv]\""
        ) from err
    return cv2


def _ximgproc():
    """OpenCV's ``ximgproc`` contrib module (the WLS filter), or an ImportError naming the build that has it."""
    ximgproc = getattr(_cv2(), "ximgproc", None)
    if ximgproc is None:
        raise ImportError(
            "SGBMStereo(wls=True) needs cv2.ximgproc, part of the OpenCV contrib build: "
            "pip uninstall opencv-python-headless && pip install opencv-contrib-python-headless "
            "(the cv extra, pip install \"mestereo[cv]\", installs it)"
        )
    return ximgproc


def auto_num_disparities(width: int) -> int:
    """Default range for images ``width`` px wide: ``width / 8`` rounded up to a multiple of 16."""
    return 16 * max(1, math.ceil(width / 8 / 16))


class SGBMStereo(nn.Module):
    """OpenCV's StereoSGBM (Hirschmüller's semi-global matching) as a stereo backend.

    ``sgbm(pair)`` maps a rectified pair ``(B, 2, 3, H, W)`` (view 0 left, float RGB in [0, 1]) to
    the left-view disparity ``(B, 1, H, W)`` in pixels of the input, with NaN where OpenCV finds no
    reliable match (its invalid value ``(minDisparity - 1) * 16``: uniqueness, left-right and
    speckle rejections, and out-of-range pixels). OpenCV's 16x fixed-point output is divided by 16,
    so values are multiples of 1/16 px. The images are quantised to 8 bits (grey by default,
    ``0.299 R + 0.587 G + 0.114 B`` as in OpenCV and Kornia) because OpenCV matches 8-bit images.

    Not differentiable: it runs without autograd on the CPU and returns tensors on the input's
    device and dtype, with no gradient. Each sample of the batch is matched separately.

    The left border. OpenCV leaves the leftmost ``num_disparities + max(min_disparity, 0)`` columns
    invalid, although most of their pixels match inside the right view at a smaller disparity. With
    ``pad_border`` (default) both views are padded on the left by that many columns (edge pixels
    repeated) before matching, and the padding is cropped afterwards: those columns get matched.
    The pixels whose match falls outside the right view (the occluded left border) then mostly take
    the disparity of the surface next to them, carried over by the smoothness term, which is right
    where that surface continues; a few stay NaN. With ``pad_border=False`` the whole strip is NaN,
    as in OpenCV. On the motorcycle sample the padding lowers bad-2 (holes counted as bad) from
    0.23 to 0.13 with the default settings.

    OpenCV always runs its internal left-right check with a tolerance of at least 1 px, whatever
    ``disp12_max_diff`` (values <= 0 act as 1).

    The WLS filter. With ``wls=True`` the SGBM map goes through OpenCV's left-right weighted least
    squares filter (``cv2.ximgproc``, the opencv-contrib build): a right matcher
    (``createRightMatcher``) gives the right view's disparity, ``createDisparityWLSFilter`` weighs
    every pixel by its left-right agreement and smooths the map under the left image's edges
    (``wls_lambda``: strength; ``wls_sigma``: how sharply image edges stop it). OpenCV's output has
    a value everywhere, but not always a disparity: it blends OpenCV's invalid marker
    (``min_disparity - 1``) into the pixels that no confident match reaches (large textureless
    areas), and leaves the marker outside its region of interest (the leftmost ``num_disparities``
    columns, matched here with ``pad_border``). So a pixel counts as a hole after WLS where the
    filtered value is below ``min_disparity``, the same rule as without WLS, or beyond the range: at a
    few pixels it cannot fill (occluded, at the left border) the filter writes its int16 maximum,
    2047.9 px. On the Motorcycle sample that leaves 0–10 pixels per exposure; on indoor scenes with
    bare walls a few percent up to about a fifth. The filter, made before any pair is matched, turns
    the matcher's own checks off (OpenCV's usage: the filter does the left-right check), so every pair
    of a batch is matched alike. ``right_disparity`` (and ``match``) filter the mirrored, swapped pair
    the same way.

    The occlusion fill. With ``holes="background"`` every hole takes the background of its row
    (:func:`~mestereo.stereo.holes.fill_hint_holes` on the map itself: the farther of the nearest matches
    left and right, each side the median of ``holes_neighbours`` of them, the median over
    ``holes_window`` rows), Hirschmueller's fill of occlusions; the map is then dense wherever a row of
    the window has a match, and every matched pixel keeps its value. It is the rule the guided network's
    preset applies to its own output (``backend=du2cnn_guided``), here without a network.

    Args:
        num_disparities: search range, a positive multiple of 16; None picks
            :func:`auto_num_disparities` from the image width (96 for the 741 px wide sample).
        min_disparity: smallest disparity searched.
        block_size: odd matching block size (1..11 usual).
        p1: smoothness penalty for a 1 px disparity change; None: ``8 * C * block_size**2``
            (C = 1 channel in grey, 3 in colour).
        p2: penalty for larger changes, > p1; None: ``32 * C * block_size**2``.
        uniqueness_ratio: margin in percent by which the best cost must beat the second best.
        speckle_window_size: largest connected region (px) of similar disparity treated as a speckle
            and invalidated; 0 disables speckle filtering.
        speckle_range: largest disparity variation (px) inside a connected region.
        disp12_max_diff: tolerance (px) of OpenCV's left-right check.
        pre_filter_cap: clip of the x-derivative prefilter.
        mode: ``"sgbm"``, ``"hh"``, ``"3way"`` or ``"hh4"`` (see :data:`MODES`).
        color: match the RGB images (C = 3) instead of their grey levels.
        pad_border: pad on the left so that the left border gets disparities (see above).
        wls: filter with OpenCV's left-right WLS filter (see above; needs ``cv2.ximgproc``).
        wls_lambda: the filter's regularisation strength (OpenCV's ``lambda``), > 0.
        wls_sigma: the filter's colour sensitivity (OpenCV's ``sigmaColor``), > 0.
        holes: ``None`` (holes stay NaN) or ``"background"`` (the occlusion fill above, after WLS
            when both are on).
        holes_window: the rows (odd) over which a hole's background is the median.
        holes_neighbours: each side's value: the median of this many nearest matches on the row.

    Example:
        >>> texture = torch.rand(1, 3, 32, 96)
        >>> pair = torch.stack([texture[..., :80], texture[..., 6:86]], dim=1)  # shifted by 6 px
        >>> disparity = SGBMStereo(num_disparities=16)(pair)
        >>> disparity.shape, round(disparity[0, 0, 10:20, 30:70].nanmedian().item())
        (torch.Size([1, 1, 32, 80]), 6)
    """

    def __init__(
        self,
        num_disparities: int | None = None,
        min_disparity: int = 0,
        block_size: int = 5,
        p1: int | None = None,
        p2: int | None = None,
        uniqueness_ratio: int = 10,
        speckle_window_size: int = 100,
        speckle_range: int = 2,
        disp12_max_diff: int = 1,
        pre_filter_cap: int = 63,
        mode: str = "3way",
        color: bool = False,
        pad_border: bool = True,
        wls: bool = False,
        wls_lambda: float = 8000.0,
        wls_sigma: float = 1.5,
        holes: str | None = None,
        holes_window: int = 31,
        holes_neighbours: int = 3,
    ) -> None:
        super().__init__()
        integers = {"num_disparities": num_disparities, "min_disparity": min_disparity, "block_size": block_size,
                    "p1": p1, "p2": p2, "uniqueness_ratio": uniqueness_ratio,
                    "speckle_window_size": speckle_window_size, "speckle_range": speckle_range,
                    "disp12_max_diff": disp12_max_diff, "pre_filter_cap": pre_filter_cap}
        for name, value in integers.items():  # OpenCV takes integers; None where a default is computed
            if (value is not None or name not in ("num_disparities", "p1", "p2")) and (
                    isinstance(value, bool) or not isinstance(value, int)):
                raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
        for name, value in {"wls_lambda": wls_lambda, "wls_sigma": wls_sigma}.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
        if num_disparities is not None and (num_disparities < 16 or num_disparities % 16):
            raise ValueError(
                f"num_disparities must be a positive multiple of 16 or None, got {num_disparities!r}"
            )
        if block_size < 1 or block_size % 2 == 0:
            raise ValueError(f"block_size must be an odd integer >= 1, got {block_size}")
        if p1 is not None and p1 < 0:
            raise ValueError(f"p1 must be >= 0, got {p1}")
        counts = {"uniqueness_ratio": uniqueness_ratio, "speckle_window_size": speckle_window_size,
                  "speckle_range": speckle_range, "pre_filter_cap": pre_filter_cap}
        for name, value in counts.items():
            if value < 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {sorted(MODES)}, got {mode!r}")
        for name, value in {"wls_lambda": wls_lambda, "wls_sigma": wls_sigma}.items():
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if holes is not None and holes != "background":
            # "cap" bounds another map by this one's background; on the map itself it would fill nothing
            raise ValueError(f"holes must be None or 'background', got {holes!r}")
        if wls:
            _ximgproc()  # fail when built, not at the first pair
        self.num_disparities = num_disparities
        self.min_disparity = int(min_disparity)
        self.block_size = int(block_size)
        self.p1 = p1
        self.p2 = p2
        self.uniqueness_ratio = int(uniqueness_ratio)
        self.speckle_window_size = int(speckle_window_size)
        self.speckle_range = int(speckle_range)
        self.disp12_max_diff = int(disp12_max_diff)
        self.pre_filter_cap = int(pre_filter_cap)
        self.mode = mode
        self.color = bool(color)
        self.pad_border = bool(pad_border)
        self.wls = bool(wls)
        self.wls_lambda = float(wls_lambda)
        self.wls_sigma = float(wls_sigma)
        self.holes = holes
        self.holes_window = check_window(holes_window, "holes_window")
        self.holes_neighbours = check_count(holes_neighbours, "holes_neighbours")
        p1_used, p2_used = self.penalties()
        if p2_used <= p1_used:
            raise ValueError(f"p2 must be greater than p1, got p1={p1_used}, p2={p2_used}")

    def penalties(self) -> tuple[int, int]:
        """The smoothness penalties ``(P1, P2)`` passed to OpenCV, defaults filled in."""
        area = (3 if self.color else 1) * self.block_size**2
        p1 = 8 * area if self.p1 is None else int(self.p1)
        p2 = max(32 * area, p1 + 1) if self.p2 is None else int(self.p2)
        return p1, p2

    def range_for(self, width: int) -> int:
        """The ``num_disparities`` used for images ``width`` px wide."""
        return self.num_disparities if self.num_disparities is not None else auto_num_disparities(width)

    def _matcher(self, num_disparities: int):
        cv2 = _cv2()
        p1, p2 = self.penalties()
        return cv2.StereoSGBM_create(
            minDisparity=self.min_disparity,
            numDisparities=num_disparities,
            blockSize=self.block_size,
            P1=p1,
            P2=p2,
            disp12MaxDiff=self.disp12_max_diff,
            preFilterCap=self.pre_filter_cap,
            uniquenessRatio=self.uniqueness_ratio,
            speckleWindowSize=self.speckle_window_size,
            speckleRange=self.speckle_range,
            mode=getattr(cv2, MODES[self.mode]),
        )

    def _to_uint8(self, pair: torch.Tensor) -> np.ndarray:
        """``(B, 2, 3, H, W)`` float -> ``(B, 2, H, W)`` grey or ``(B, 2, H, W, 3)`` RGB uint8."""
        # NumPy, not torch: on a busy 2-core machine, torch's two intra-op threads made this
        # conversion take about 50 ms for the sample, against 3 ms here.
        images = pair.detach().to("cpu", torch.float32).numpy()
        if self.color:
            images = images.transpose(0, 1, 3, 4, 2)
        else:
            images = 0.299 * images[:, :, 0] + 0.587 * images[:, :, 1] + 0.114 * images[:, :, 2]
        return np.ascontiguousarray(np.clip(np.rint(images * 255), 0, 255).astype(np.uint8))

    def _left_disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Left-view disparity of uint8 ``(B, H, W[, 3])`` views, float32 ``(B, H, W)`` with NaN holes."""
        width = left.shape[2]
        num = self.range_for(width)
        reach = num + max(self.min_disparity, 0)  # OpenCV needs images wider than this
        if not self.pad_border and width <= reach:
            raise ValueError(
                f"pair width {width} must exceed num_disparities + max(min_disparity, 0) = {reach} "
                "with pad_border=False"
            )
        pad = reach if self.pad_border else 0
        matcher = self._matcher(num)
        # made before any pair is matched: OpenCV's WLS filter switches its matcher's own checks off (the filter
        # does the left-right check), so every pair of the batch is matched the same way, as OpenCV's usage does
        filtering = self._wls_filter(matcher) if self.wls else None
        spec = ((0, 0), (pad, 0)) + ((0, 0),) * (left.ndim - 3)
        out = np.empty(left.shape[:3], dtype=np.float32)
        for b in range(left.shape[0]):
            view_l, view_r = np.pad(left[b], spec, mode="edge"), np.pad(right[b], spec, mode="edge")
            fixed = matcher.compute(view_l, view_r)
            if filtering is not None:
                right_matcher, wls = filtering
                fixed = wls.filter(fixed, view_l, disparity_map_right=right_matcher.compute(view_r, view_l))
            fixed = fixed[:, pad:]
            disparity = fixed.astype(np.float32) / 16.0
            # below the range: OpenCV's invalid marker; beyond it: the filter's int16 saturation (32767), never a match
            disparity[(fixed < self.min_disparity * 16) | (fixed >= (self.min_disparity + num) * 16)] = np.nan
            out[b] = disparity
        return out

    def _wls_filter(self, matcher) -> tuple:
        """OpenCV's right matcher and left-right WLS filter for ``matcher`` (whose checks the filter turns off)."""
        ximgproc = _ximgproc()
        right_matcher = ximgproc.createRightMatcher(matcher)
        wls = ximgproc.createDisparityWLSFilter(matcher)
        wls.setLambda(self.wls_lambda)
        wls.setSigmaColor(self.wls_sigma)
        return right_matcher, wls

    def _right_disparity(self, views: np.ndarray) -> np.ndarray:
        """Right-view disparity of uint8 views ``(B, 2, H, W[, 3])``: match the mirrored, swapped pair."""
        mirrored = views[:, :, :, ::-1]
        return np.ascontiguousarray(self._left_disparity(mirrored[:, 1], mirrored[:, 0])[:, :, ::-1])

    def _check(self, pair: torch.Tensor) -> None:
        check_tensor(pair, "pair")
        check_shape(pair, "pair", "B,2,3,H,W")
        check_float(pair, "pair")
        check_range(pair, "pair")

    def _as_output(self, disparity: np.ndarray, like: torch.Tensor) -> torch.Tensor:
        out = torch.from_numpy(disparity).unsqueeze(1)
        if self.holes is not None:
            out = fill_hint_holes(out, out, self.holes, self.holes_window, self.holes_neighbours)
        return out.to(device=like.device, dtype=like.dtype)

    @torch.no_grad()
    def forward(self, pair: torch.Tensor) -> torch.Tensor:
        """Left-view disparity ``(B, 1, H, W)`` of ``pair`` ``(B, 2, 3, H, W)``, NaN at holes (unless filled)."""
        self._check(pair)
        views = self._to_uint8(pair)
        return self._as_output(self._left_disparity(views[:, 0], views[:, 1]), pair)

    @torch.no_grad()
    def right_disparity(self, pair: torch.Tensor) -> torch.Tensor:
        """Right-view disparity ``(B, 1, H, W)``: right pixel ``x`` matches left pixel ``x + d``.

        Mirroring both views turns the right view into a left (reference) view: it matches the
        horizontally flipped pair with left and right swapped, then flips the result back. Holes
        are NaN, the occluded right border among them.
        """
        self._check(pair)
        return self._as_output(self._right_disparity(self._to_uint8(pair)), pair)

    @torch.no_grad()
    def match(self, pair: torch.Tensor) -> dict[str, torch.Tensor]:
        """Both views' disparities: ``{"disparity": (B, 1, H, W), "disparity_right": (B, 1, H, W)}``.

        The same as ``forward(pair)`` (left view) and ``right_disparity(pair)``, with one 8-bit
        conversion.
        """
        self._check(pair)
        views = self._to_uint8(pair)
        return {
            "disparity": self._as_output(self._left_disparity(views[:, 0], views[:, 1]), pair),
            "disparity_right": self._as_output(self._right_disparity(views), pair),
        }

    def extra_repr(self) -> str:
        names = ("num_disparities", "min_disparity", "block_size", "p1", "p2", "uniqueness_ratio",
                 "speckle_window_size", "speckle_range", "disp12_max_diff", "pre_filter_cap", "mode",
                 "color", "pad_border", "wls", "wls_lambda", "wls_sigma", "holes", "holes_window",
                 "holes_neighbours")
        return ", ".join(f"{name}={getattr(self, name)!r}" for name in names)
