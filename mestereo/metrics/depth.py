"""The paper's depth metrics and the stereo field's disparity metrics, per sample, on valid pixels only."""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
from kornia.metrics import kitti_d1_error, mean_absolute_disparity_error, mean_bad_pixel_error

from mestereo._checks import check_float, check_shape, check_tensor
from mestereo.geometry.depth import CameraValue, disparity_to_depth
from mestereo.metrics._reduce import masked_mean
from mestereo.metrics.ssim import masked_ssim

SPACES = ("disparity", "depth")
#: Keys of :func:`depth_metrics` in both spaces.
DEPTH_KEYS = (
    "abs_rel", "sq_rel", "log10", "rmse_log10", "rmse", "rmse_log",
    "delta1", "delta2", "delta3", "ssim", "epe", "density",
)
#: Keys added in disparity space only: their thresholds are in pixels.
STEREO_KEYS = ("bad1", "bad2", "bad3", "d1")


def _check_map(x: object, name: str) -> torch.Tensor:
    check_tensor(x, name)
    check_shape(x, name, "B,1,H,W")
    check_float(x, name)
    return x


def depth_metrics(
    pred: torch.Tensor,
    gt: torch.Tensor,
    valid: torch.Tensor | None = None,
    *,
    space: str = "disparity",
    min_value: float | None = None,
    max_value: float | None = None,
    ssim_window: int = 11,
    log_floor: torch.Tensor | float | None = None,
) -> dict[str, torch.Tensor]:
    r"""Error metrics of a predicted map against its ground truth, one value per sample.

    Evaluation only (no gradient flows). The metrics are computed on whatever the two maps hold;
    ``space`` says which it is (``"disparity"`` in pixels, or ``"depth"``) and picks the key set.
    The paper reports its metrics on depth: use :func:`metrics_on_depth` (or convert both maps with
    :class:`~mestereo.DisparityToDepth` first and pass ``space="depth"``). The stereo metrics
    (EPE, bad-k, D1) are meant for disparity.

    Pixels. A pixel is *valid* where ``valid`` is True (all pixels when None) and the ground truth
    is finite and > 0 (NaN/inf mark unknown ground truth; the ratio metrics need it positive),
    and, when given, ``min_value <= gt <= max_value``. A *hole* is a valid pixel whose prediction
    is not finite (NaN, as classical matchers mark them, or inf). Holes count as bad in ``bad1..3``
    and ``d1`` (as the Middlebury and KITTI benchmarks count them) and are left out of every other
    metric, which therefore describe the predicted pixels only; ``density`` says how many those
    are. Finite predictions are clamped to ``[min_value, max_value]`` when given (the usual depth
    evaluation protocol, e.g. ``max_value=80`` m on KITTI).

    With :math:`y` the prediction, :math:`y^*` the ground truth and :math:`T` the valid,
    predicted pixels of a sample:

    - ``abs_rel`` :math:`= \frac{1}{|T|}\sum |y - y^*| / y^*`;
      ``sq_rel`` :math:`= \frac{1}{|T|}\sum (y - y^*)^2 / y^*`;
      ``rmse`` :math:`= \sqrt{\frac{1}{|T|}\sum (y - y^*)^2}` (paper, eqs. 5-7).
    - ``log10`` :math:`= \frac{1}{|T|}\sum |\log_{10} y - \log_{10} y^*|`, the mean absolute log10
      error that the compared methods (MiDaS, Eigen et al.) report under that name.
      ``rmse_log10`` :math:`= \sqrt{\frac{1}{|T|}\sum (\log_{10} y - \log_{10} y^*)^2}`, the
      paper's equation 8 as printed (a root-mean-square of log differences, base 10).
      ``rmse_log`` is the same with natural logarithms (Eigen's "RMSE log"). A prediction
      :math:`\le 0` has an infinite log error (pass ``min_value`` to clamp, or ``log_floor``).
    - ``delta1..3``: fraction of :math:`T` with :math:`\max(y/y^*, y^*/y) < 1.25^k`; a
      prediction :math:`\le 0` fails.
    - ``ssim``: mean SSIM (:func:`kornia.metrics.ssim`, Gaussian window of ``ssim_window`` taps)
      over :math:`T`, both maps normalised by the ground truth's range over :math:`T`; pixels
      outside :math:`T` are set to the same constant in both maps and left out of the mean (see
      :func:`~mestereo.metrics.ssim.masked_ssim`).
    - ``epe``: mean absolute error over :math:`T`, in the maps' unit
      (:func:`kornia.metrics.mean_absolute_disparity_error`).
    - ``density``: :math:`|T|` / number of valid pixels.
    - disparity space only: ``bad1``, ``bad2``, ``bad3``, fraction of valid pixels with
      :math:`|y - y^*| > 1, 2, 3` px or a hole (:func:`kornia.metrics.mean_bad_pixel_error`);
      ``d1``, KITTI's outliers, :math:`|y - y^*| > 3` px and :math:`> 5\%` of :math:`y^*`, or a
      hole (:func:`kornia.metrics.kitti_d1_error`).

    A sample with no valid pixel gets NaN everywhere; one whose valid pixels are all holes gets NaN
    except ``density`` = 0 and ``bad*`` = ``d1`` = 1.

    Args:
        pred: ``(B, 1, H, W)`` float prediction, NaN (or inf) at its holes.
        gt: ``(B, 1, H, W)`` float ground truth, NaN/inf (or <= 0) where unknown.
        valid: optional ``(B, 1, H, W)`` bool mask of the pixels to evaluate.
        space: ``"disparity"`` or ``"depth"``, what the maps hold.
        min_value: if given, ground truth below it is invalid and predictions are clamped up to it.
        max_value: if given, ground truth above it is invalid and predictions are clamped down to it.
        ssim_window: odd number of taps of the SSIM window.
        log_floor: if given (a number or a ``(B,)`` tensor), predictions below it count as it in the three log
            metrics only, e.g. :func:`farthest_disparity`, the scene's far limit in disparity, so that one
            prediction of 0 px (infinitely far) does not make them infinite; the other metrics keep the prediction.

    Returns:
        dict from metric name to a ``(B,)`` tensor in the promoted dtype of ``pred``, ``gt`` and float32:
        :data:`DEPTH_KEYS`, plus :data:`STEREO_KEYS` in disparity space.

    Example:
        >>> gt = torch.tensor([[[[10.0, 20.0], [30.0, float("nan")]]]])
        >>> pred = torch.tensor([[[[11.0, 20.0], [float("nan"), 5.0]]]])
        >>> m = depth_metrics(pred, gt)
        >>> m["epe"], m["bad1"], m["density"]
        (tensor([0.5000]), tensor([0.3333]), tensor([0.6667]))
    """
    _check_map(pred, "pred")
    _check_map(gt, "gt")
    if pred.shape != gt.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and gt {tuple(gt.shape)} must have the same shape")
    if space not in SPACES:
        raise ValueError(f"space must be one of {SPACES}, got {space!r}")
    if min_value is not None and max_value is not None and not min_value < max_value:
        raise ValueError(f"min_value ({min_value}) must be below max_value ({max_value})")
    # Half precision would overflow the sums over an image: compute in float32 at least.
    dtype = torch.promote_types(torch.promote_types(pred.dtype, gt.dtype), torch.float32)
    pred, gt = pred.detach().to(dtype), gt.detach().to(dtype)

    mask = torch.isfinite(gt) & (gt > 0)
    if valid is not None:
        check_tensor(valid, "valid")
        if valid.dtype != torch.bool:
            raise TypeError(f"valid must be a bool tensor, got dtype {valid.dtype}")
        if valid.shape != gt.shape:
            raise ValueError(f"valid must have the shape of gt {tuple(gt.shape)}, got {tuple(valid.shape)}")
        mask &= valid.to(gt.device)
    if min_value is not None:
        mask &= gt >= min_value
    if max_value is not None:
        mask &= gt <= max_value
    predicted = torch.isfinite(pred)
    if min_value is not None or max_value is not None:
        pred = torch.where(predicted, pred.clamp(min=min_value, max=max_value), pred)
    evaluated = mask & predicted

    # Safe stand-ins outside the evaluated pixels keep NaN/inf out of the arithmetic below.
    one = torch.ones((), dtype=dtype, device=gt.device)
    y = torch.where(evaluated, pred, one)
    y_gt = torch.where(evaluated, gt, one)
    error = y - y_gt
    logged = y
    if log_floor is not None:
        floor = torch.as_tensor(log_floor, dtype=dtype, device=gt.device)
        logged = torch.maximum(y, floor.reshape(-1, 1, 1, 1) if floor.ndim else floor)
    log_error = logged.clamp_min(0).log() - y_gt.log()  # -inf where it is <= 0
    ratio = torch.where(y > 0, torch.maximum(y / y_gt, y_gt / y), torch.full_like(y, float("inf")))

    def mean(x: torch.Tensor) -> torch.Tensor:
        return masked_mean(x, evaluated)

    out = {
        "abs_rel": mean(error.abs() / y_gt),
        "sq_rel": mean(error.square() / y_gt),
        "log10": mean(log_error.abs() / math.log(10)),
        "rmse_log10": mean((log_error / math.log(10)).square()).sqrt(),
        "rmse": mean(error.square()).sqrt(),
        "rmse_log": mean(log_error.square()).sqrt(),
    }
    for k in (1, 2, 3):
        out[f"delta{k}"] = mean((ratio < 1.25**k).to(dtype))
    out["ssim"] = masked_ssim(pred, gt, evaluated, ssim_window)
    out["epe"] = mean(mean_absolute_disparity_error(y, y_gt, evaluated, reduction="none"))
    out["density"] = masked_mean(predicted.to(dtype), mask)
    if space == "disparity":
        # A hole becomes +inf: farther than any threshold, so Kornia's counts take it as bad.
        with_holes = torch.where(predicted, pred, torch.full_like(pred, float("inf")))
        gt_safe = torch.where(mask, gt, one)
        for k in (1, 2, 3):
            bad = mean_bad_pixel_error(with_holes, gt_safe, float(k), mask, reduction="none")
            out[f"bad{k}"] = masked_mean(bad, mask)
        out["d1"] = masked_mean(kitti_d1_error(with_holes, gt_safe, 3.0, 0.05, mask, reduction="none"), mask)
    return out


def cap_to_farthest(
    disp_pred: torch.Tensor,
    disp_gt: torch.Tensor,
    doffs: CameraValue = 0.0,
    valid: torch.Tensor | None = None,
) -> torch.Tensor:
    """Predicted disparities raised to the smallest ground-truth disparity of their sample: in depth, no
    prediction is farther than the farthest point the scene holds.

    The depth evaluation protocols cap predictions at a far limit (KITTI's 80 m, NYU's 10 m); here the limit
    is the scene's own. Without it one pixel decides the ratio metrics: with ``doffs = 0`` a disparity of
    1e-30 px lies 1e30 times as far as one of 1 px, and ``abs_rel`` over the image is about that large. In disparity,
    the cap also takes a prediction at or beyond infinity (``d + doffs <= 0``) to the far limit instead of
    making it a hole. Holes (NaN) stay holes. The ground truth counts where it is finite with
    ``d + doffs > 0`` (and ``valid``, when given); a sample without such a pixel is left as it is.
    ``(B, 1, H, W)`` both; ``doffs`` a number or a ``(B,)`` tensor.

    Example:
        >>> gt = torch.tensor([[[[10.0, 4.0], [8.0, float("nan")]]]])
        >>> pred = torch.tensor([[[[11.0, 1e-30], [-2.0, float("nan")]]]])
        >>> cap_to_farthest(pred, gt).flatten().tolist()
        [11.0, 4.0, 4.0, nan]
    """
    _check_map(disp_pred, "disp_pred")
    if disp_pred.shape != disp_gt.shape:
        raise ValueError(f"disp_pred {tuple(disp_pred.shape)} and disp_gt {tuple(disp_gt.shape)} "
                         "must have the same shape")
    smallest = farthest_disparity(disp_gt, doffs, valid).view(-1, 1, 1, 1)
    floor = torch.where(torch.isfinite(smallest), smallest, torch.full_like(smallest, -float("inf")))
    floor = floor.to(disp_pred.dtype)
    return torch.where(torch.isfinite(disp_pred), torch.maximum(disp_pred, floor), disp_pred)


def farthest_disparity(
    disp_gt: torch.Tensor, doffs: CameraValue = 0.0, valid: torch.Tensor | None = None
) -> torch.Tensor:
    """The smallest known ground-truth disparity of each sample, the scene's farthest point: ``(B, 1, H, W) -> (B,)``.

    The ground truth counts where it is finite with ``d + doffs > 0`` (and ``valid``, when given); a sample without
    such a pixel gets ``inf``. ``doffs`` a number or a ``(B,)`` tensor.

    Example:
        >>> farthest_disparity(torch.tensor([[[[10.0, 4.0], [8.0, float("nan")]]]]))
        tensor([4.])
    """
    _check_map(disp_gt, "disp_gt")
    offset = torch.as_tensor(doffs, dtype=disp_gt.dtype, device=disp_gt.device).reshape(-1, 1, 1, 1)
    known = torch.isfinite(disp_gt) & (disp_gt + offset > 0)
    if valid is not None:
        if not isinstance(valid, torch.Tensor) or valid.dtype != torch.bool or valid.shape != disp_gt.shape:
            raise TypeError(f"valid must be a bool tensor of shape {tuple(disp_gt.shape)}, got "
                            f"{getattr(valid, 'dtype', type(valid).__name__)} {tuple(getattr(valid, 'shape', ()))}")
        known &= valid
    return torch.where(known, disp_gt, torch.full_like(disp_gt, float("inf"))).amin(dim=(1, 2, 3))


def metrics_on_depth(
    disp_pred: torch.Tensor,
    disp_gt: torch.Tensor,
    calib: Mapping[str, CameraValue],
    valid: torch.Tensor | None = None,
    *,
    cap_far: bool = False,
    **kwargs,
) -> dict[str, torch.Tensor]:
    """The paper's metrics on depth, from predicted and ground-truth disparities and a calibration.

    Both maps go through :func:`~mestereo.geometry.disparity_to_depth` with ``calib['baseline']``,
    ``calib['focal']`` and ``calib.get('doffs', 0)`` (NaN where ``d + doffs <= 0``: an unknown
    ground truth or a hole), then :func:`depth_metrics` with ``space="depth"``. A non-finite predicted
    disparity (NaN or +-inf) is a hole, as in :func:`depth_metrics`. The depth unit is
    the baseline's (Middlebury: mm). ``kwargs`` (``min_value``, ``max_value``, ``ssim_window``)
    pass through, in depth units. With ``cap_far`` the predictions first go through
    :func:`cap_to_farthest`: none is farther than the farthest ground truth of its sample.

    Example:
        >>> calib = {"baseline": 193.001, "focal": 994.978, "doffs": 31.086}
        >>> gt = torch.full((1, 1, 4, 4), 40.0)
        >>> m = metrics_on_depth(gt + 1.0, gt, calib)
        >>> round(m["abs_rel"].item(), 4)
        0.0139
    """
    for key in ("baseline", "focal"):
        if key not in calib:
            raise ValueError(f"calib must hold {key!r}, got keys {sorted(calib)}")
    _check_map(disp_pred, "disp_pred")
    _check_map(disp_gt, "disp_gt")
    doffs = calib.get("doffs", 0.0)
    disp_pred = disp_pred.detach()
    # disparity_to_depth takes +inf to depth 0, which depth_metrics would count as predicted: make it a hole first.
    disp_pred = torch.where(torch.isfinite(disp_pred), disp_pred, torch.full_like(disp_pred, float("nan")))
    if cap_far:
        disp_pred = cap_to_farthest(disp_pred, disp_gt, doffs, valid)
    depth_pred = disparity_to_depth(disp_pred, calib["baseline"], calib["focal"], doffs)
    depth_gt = disparity_to_depth(disp_gt.detach(), calib["baseline"], calib["focal"], doffs)
    return depth_metrics(depth_pred, depth_gt, valid, space="depth", **kwargs)
