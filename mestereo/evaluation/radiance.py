"""Radiance quality where the truth is known: the sample's simulated brackets come from a known linear radiance.

``python -m mestereo.evaluation.radiance`` prints our agreement with OpenCV on the sample (response, merges,
RGBE files: :func:`opencv_agreement`) and the log-radiance PSNR against the truth of our Debevec and
Robertson merges, OpenCV's, and a learnable response fitted by gradient descent
(:func:`fit_response`): :func:`quality_table`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import kornia
import numpy as np
import torch

from mestereo.data import sample_motorcycle
from mestereo.data.lighting import stereo_illumination
from mestereo.data.sample import motorcycle_pair
from mestereo.hdr.calibrate import calibrate_debevec
from mestereo.hdr.levels import LEVELS, hat_weights, lookup
from mestereo.hdr.merge import HDRMerge, merge_debevec, merge_robertson
from mestereo.hdr.rgbe import read_hdr, write_hdr
from mestereo.hdr.times import item_times
from mestereo.image import to_unit_float


def log_radiance_psnr(pred: torch.Tensor, truth: torch.Tensor, valid: torch.Tensor | None = None) -> float:
    """PSNR (dB) of ``ln pred`` against ``ln truth``, ``(3, H, W)`` each, after the best per-channel log shift.

    A recovered radiance is known up to one scale per channel (the response's anchor), so each
    channel's mean log difference is removed first; the peak is the truth's log range on ``valid``.

    Example:
        >>> t = torch.rand(3, 8, 8) + 0.1
        >>> log_radiance_psnr(5 * t, t) > 100
        True
    """
    keep = (truth > 0) & (pred > 0)
    if valid is not None:
        keep = keep & valid
    diffs, logs = [], []
    for c in range(3):
        d = pred[c][keep[c]].double().log() - truth[c][keep[c]].double().log()
        diffs.append(d - d.mean())
        logs.append(truth[c][keep[c]].double().log())
    diff, log_truth = torch.cat(diffs), torch.cat(logs)
    mse = diff.square().mean()
    peak = log_truth.max() - log_truth.min()
    return float(10 * torch.log10(peak.square() / mse.clamp_min(1e-30)))


def fit_response(levels: torch.Tensor, times: torch.Tensor, steps: int = 300, lr: float = 0.05,
                 smoothness: float = 10.0, pixels: int = 20000, seed: int = 0) -> HDRMerge:
    """A learnable :class:`HDRMerge` fitted to a bracket by Adam on Debevec's objective.

    The loss is the hat-weighted spread of ``g(z_j) - ln t_j`` over the exposures of each pixel
    (zero when every exposure agrees on the radiance) plus ``smoothness`` times the weighted
    squared second differences of ``g``; ``levels`` ``(N, 3, H, W)`` uint8, ``pixels`` random
    pixels per step.
    """
    merge = HDRMerge(learnable=True)
    opt = torch.optim.Adam(merge.parameters(), lr=lr)
    g = torch.Generator().manual_seed(seed)
    flat = to_unit_float(levels).flatten(2)  # (N, 3, P)
    log_t = times.to(torch.float32).log()[:, None, None]
    w_levels = hat_weights()
    for _ in range(steps):
        pick = torch.randint(flat.shape[-1], (pixels,), generator=g)
        z = flat[..., pick] * (LEVELS - 1)
        w = lookup(w_levels, z).mean(1, keepdim=True)
        log_g = merge.log_response()
        log_e = lookup(log_g, z, channel_dim=1) - log_t
        mean = (w * log_e).sum(0) / w.sum(0)
        data = (w * (log_e - mean).square()).sum() / w.sum()
        curve = (w_levels[1:-1, None] * (log_g[:-2] - 2 * log_g[1:-1] + log_g[2:])).square().mean()
        loss = data + smoothness * curve
        opt.zero_grad()
        loss.backward()
        opt.step()
    return merge


def sample_truth(item: dict | None = None) -> tuple[dict, torch.Tensor]:
    """The sample item (default lighting) and the left view's true linear radiance ``(3, H, W)`` per unit time."""
    item = sample_motorcycle() if item is None else item
    pair, disparity = motorcycle_pair()
    field = stereo_illumination("ramp", disparity, stops=6.0)[0, 0]
    return item, kornia.color.rgb_to_linear_rgb(pair[0]) * field


def quality_table() -> dict[str, float]:
    """Log-radiance PSNR (dB) against the truth on the sample's left view, per merge."""
    import cv2
    item, truth = sample_truth()
    levels = torch.round(item["stereo"][:, 0] * 255).to(torch.uint8)
    times = item_times(item)
    seen = ((levels >= 1) & (levels <= 254)).all(1).any(0)  # some exposure records the pixel
    valid = seen[None].expand(3, -1, -1)
    response = calibrate_debevec(levels, times)
    stack = to_unit_float(levels)[None]
    images = [np.ascontiguousarray(x.permute(1, 2, 0).numpy()) for x in levels]
    t32 = times.numpy().astype(np.float32)
    r = cv2.createCalibrateDebevec(70, 10.0, False).process(images, t32)  # OpenCV's own calibration

    def cv(m):
        return torch.from_numpy(m.process(images, t32, r).transpose(2, 0, 1).copy())

    with torch.no_grad():
        ours = HDRMerge(response)(stack, times)[0]
        robertson = HDRMerge(response, method="robertson")(stack, times)[0]
    learned = fit_response(levels, times)
    with torch.no_grad():
        learned_radiance = learned(stack, times)[0]
    return {
        "mestereo debevec (calibrate_debevec + merge_debevec)": log_radiance_psnr(ours, truth, valid),
        "OpenCV debevec (CalibrateDebevec + MergeDebevec)":
            log_radiance_psnr(cv(cv2.createMergeDebevec()), truth, valid),
        "mestereo robertson (calibrated response)": log_radiance_psnr(robertson, truth, valid),
        "OpenCV robertson (OpenCV's calibrated response)":
            log_radiance_psnr(cv(cv2.createMergeRobertson()), truth, valid),
        "mestereo learnable response (fit_response)": log_radiance_psnr(learned_radiance, truth, valid),
        "share of pixels recorded by some exposure": float(seen.float().mean()),
    }


def opencv_agreement() -> dict[str, float]:
    """Our figures against OpenCV's on the sample's left view: response, merges, RGBE files."""
    import cv2
    item = sample_motorcycle()
    levels = torch.round(item["stereo"][:, 0] * 255).to(torch.uint8)
    times = item_times(item)
    images = [np.ascontiguousarray(x.permute(1, 2, 0).numpy()) for x in levels]
    t32 = times.numpy().astype(np.float32)
    ours = calibrate_debevec(levels, times).numpy()
    ref = cv2.createCalibrateDebevec(70, 10.0, False).process(images, t32).reshape(256, 3)
    dlog = np.log(ours) - np.log(ref)
    figures = {
        "calibrate: max |log g - log g_cv|, levels 1-254": float(np.abs(dlog[1:255]).max()),
        "calibrate: OpenCV's |log g_cv(128)| (its anchor g(128) = 0 missed)": float(np.abs(np.log(ref[128])).max()),
        "calibrate: same, OpenCV's curve shifted onto its anchor": float(np.abs(dlog - dlog[128])[1:255].max()),
    }
    stack = to_unit_float(levels)[None]
    response = torch.from_numpy(ref)
    for name, ours_merge, cv_merge in (("debevec", merge_debevec, cv2.createMergeDebevec()),
                                       ("robertson", merge_robertson, cv2.createMergeRobertson())):
        got = ours_merge(stack, times, response)[0].permute(1, 2, 0).numpy()
        want = cv_merge.process(images, t32, ref.reshape(256, 1, 3))
        rel = np.abs(got - want) / np.maximum(np.abs(want), 1e-30)
        figures[f"merge {name}: max relative error"] = float(rel.max())
        figures[f"merge {name}: 99th percentile relative error"] = float(np.percentile(rel, 99))
    radiance = merge_debevec(stack, times, response)[0]
    top = radiance.amax(0).numpy()
    with tempfile.TemporaryDirectory() as tmp:
        ours_file, cv_file = Path(tmp) / "ours.hdr", Path(tmp) / "cv.hdr"
        write_hdr(ours_file, radiance)
        cv2.imwrite(str(cv_file), np.ascontiguousarray(radiance.permute(1, 2, 0).numpy()[..., ::-1]))
        back = read_hdr(ours_file).numpy()
        by_cv = cv2.imread(str(ours_file), cv2.IMREAD_UNCHANGED)[..., ::-1].transpose(2, 0, 1)
        of_cv = read_hdr(cv_file).numpy()
    x = radiance.numpy()
    figures["rgbe: round trip, max |error| / max(R, G, B)"] = float((np.abs(back - x) / top).max())
    figures["rgbe: OpenCV reads ours, max |error| / max(R, G, B)"] = float((np.abs(by_cv - x) / top).max())
    figures["rgbe: we read OpenCV's, max |error| / max(R, G, B)"] = float((np.abs(of_cv - x) / top).max())
    return figures


if __name__ == "__main__":
    torch.set_num_threads(1)
    for name, value in {**opencv_agreement(), **quality_table()}.items():
        print(f"{name:70s} {value:.4g}")
