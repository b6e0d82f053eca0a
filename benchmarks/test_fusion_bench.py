"""Fusion-stage speed on the motorcycle image (500 x 741), 3 exposures, against OpenCV in the same run.

The ``interleaved`` rows alternate ours and the anchor over 7 rounds and report the median ratio with
its spread; the compiled rows compile first (not timed; the seconds go to the row's extra info).
CUDA rows run where a GPU is present.
"""

import time

import cv2
import numpy as np
import pytest
import skimage.data
import torch

from mestereo import DisparityFusion, ExposureFusion, LearnedFusion
from mestereo.fusion.learned import fusion_features, masked_softmax
from mestereo.fusion.pyramid import pyr_down, pyr_up
from mestereo.image import to_unit_float

try:
    from mestereo.fusion.compiled import CompiledFusion
except ImportError:  # an older tree, measured for comparison: plain torch.compile
    CompiledFusion = None

DEVICES = [
    "cpu",
    pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")),
]

# conf/fusion/confident.yaml (the apps' default fusion)
CONFIDENT = dict(
    contrast=0.0374, exposure=1.2273, consistency=0.4927, snr=0.3689, confidence=3.9671, sigma=0.163, tau=2.0296,
    window=7, levels=1, median_kernel=3, method="median", response="srgb",
)


@pytest.fixture(scope="module")
def stack_u8():
    left = skimage.data.stereo_motorcycle()[0].astype(np.float64) / 255
    return [np.round(255 * np.clip(left**2.2 * 2.0**ev, 0, 1) ** (1 / 2.2)).astype(np.uint8) for ev in (-2, 0, 2)]


@pytest.fixture(scope="module")
def disparities():
    gt = skimage.data.stereo_motorcycle()[2]
    gt = np.where(np.isfinite(gt), gt, 30.0).astype(np.float32)
    rng = np.random.default_rng(0)
    noisy = [gt + rng.normal(0, 1, gt.shape).astype(np.float32) for _ in range(3)]
    left = torch.from_numpy(np.stack(noisy))[None, :, None]
    right = left + torch.from_numpy(rng.normal(0, 0.5, left.shape).astype(np.float32))
    return left, right


@pytest.fixture(scope="module")
def mertens(stack_u8):
    merge = cv2.createMergeMertens(1.0, 1.0, 1.0)
    return lambda: merge.process(stack_u8)


def _as_tensor(stack, device="cpu"):
    return torch.from_numpy(np.stack(stack)).permute(0, 3, 1, 2)[None].to(device)


def _compile(module, benchmark, *example):
    """The offered compiled path, warmed up on ``example``; the compile seconds go to the row."""
    if CompiledFusion is None:
        fast = torch.compile(module, dynamic=False)
    else:
        fast = CompiledFusion(module, fallback=False)
    start = time.perf_counter()
    with torch.inference_mode():
        fast(*example)
    benchmark.extra_info["compile_s"] = time.perf_counter() - start
    return fast


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("path", ["eager", "compiled"])
def test_exposure_fusion(benchmark, interleaved, stack_u8, mertens, device, path):
    fuse = ExposureFusion(1.0, 1.0, 1.0).to(device)
    if path == "compiled":
        fuse = _compile(fuse, benchmark, to_unit_float(_as_tensor(stack_u8, device)))
    interleaved(
        benchmark, f"ExposureFusion, uint8 in, {path}, {device}",
        lambda: fuse(to_unit_float(_as_tensor(stack_u8, device))), mertens, device,
    )


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("path", ["eager", "compiled"])
def test_fixed_disparity_fusion(benchmark, interleaved, stack_u8, disparities, mertens, device, path):
    fuse = DisparityFusion().to(device)
    images = to_unit_float(_as_tensor(stack_u8, device))
    d = disparities[0].to(device)
    if path == "compiled":
        fuse = _compile(fuse, benchmark, d, images)
    interleaved(benchmark, f"DisparityFusion() fixed, {path}, {device}", lambda: fuse(d, images), mertens, device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("path", ["eager", "compiled"])
def test_confident_fusion(benchmark, interleaved, stack_u8, disparities, mertens, device, path):
    # weights + blend with the right-view disparities given (the matcher's work not counted)
    fuse = DisparityFusion(**CONFIDENT).to(device)
    images = to_unit_float(_as_tensor(stack_u8, device))
    d, dr = (t.to(device) for t in disparities)
    if path == "compiled":
        fuse = _compile(fuse, benchmark, d, images, dr)
    interleaved(benchmark, f"confident fusion, {path}, {device}", lambda: fuse(d, images, dr), mertens, device)


@pytest.fixture(scope="module")
def holed(disparities):
    """The disparities with 12 % holes (NaN), about what SGBM leaves on the sample."""
    left, right = (t.clone() for t in disparities)
    rng = np.random.default_rng(1)
    for t in (left, right):
        t[torch.from_numpy(rng.random(t.shape) < 0.12)] = float("nan")
    return left, right


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("part", ["weights + blend", "measures", "whole, with fill"])
def test_learned_fusion(benchmark, interleaved, stack_u8, holed, mertens, device, part):
    # conf/fusion/learned.yaml with its shipped weights; "weights + blend": the network, the masked softmax and
    # the weighted mean from the measures (fusion_features, computed once before); "measures": those inputs alone
    fusion = LearnedFusion(weights="learned_fusion_sgbm", method="mean").to(device).eval()
    images = to_unit_float(_as_tensor(stack_u8, device))
    d, dr = (t.to(device) for t in holed)
    if part == "weights + blend":
        with torch.inference_mode():
            features = fusion_features(d, images, dr)
        fusion.fill = False

        def ours():
            return fusion.blend(d, masked_softmax(fusion.net(features), d.isfinite()))
    elif part == "measures":
        def ours():
            return fusion_features(d, images, dr)
    else:
        def ours():
            return fusion(d, images, dr)
    interleaved(benchmark, f"learned fusion, {part}, {device}", ours, mertens, device)


@pytest.mark.parametrize("device", DEVICES)
def test_learned_fusion_compiled(benchmark, interleaved, stack_u8, holed, mertens, device):
    # the whole learned fusion through the offered compiled path (its fill runs eagerly inside the graph)
    fusion = LearnedFusion(weights="learned_fusion_sgbm", method="mean").to(device).eval()
    images = to_unit_float(_as_tensor(stack_u8, device))
    d, dr = (t.to(device) for t in holed)
    fast = _compile(fusion, benchmark, d, images, dr)
    interleaved(benchmark, f"learned fusion, whole, with fill, compiled, {device}", lambda: fast(d, images, dr),
                mertens, device)


@pytest.mark.parametrize("device", DEVICES)
def test_pyramid(benchmark, interleaved, stack_u8, device):
    img = stack_u8[1].astype(np.float32) / 255
    x = torch.from_numpy(img).permute(2, 0, 1)[None].contiguous().to(device)
    size = tuple(x.shape[-2:])
    interleaved(
        benchmark, f"pyr_down + pyr_up, 3-channel float, {device}",
        lambda: pyr_up(pyr_down(x), size), lambda: cv2.pyrUp(cv2.pyrDown(img), dstsize=img.shape[1::-1]), device,
    )
