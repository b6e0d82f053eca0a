"""The whole default ``mestereo infer`` on a sequence (a folder of frames ``root/<frame>/left|right``,
741×500, 3 exposures each): frames per second, against the OpenCV parts of the same work on the same
frames (SGBM + WLS on every exposure's pair, both views, and ``MergeMertens`` of the left images).

The app reads each frame's files, matches, fuses, merges the radiance and writes every output (PFM, PNG,
HDR, PLY); the anchor only computes. One model serves every frame: the first frame's time includes the
warm-up, which ``infer`` reports apart.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest
from skimage import io as skio

from mestereo.apps.cli import run_app
from mestereo.data.sample import sample_motorcycle

FRAMES = 4


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """``FRAMES`` frame folders of the sample, each lit and noised with its own seed (uint8 PNGs)."""
    root = tmp_path_factory.mktemp("sequence")
    pairs = []
    for f in range(FRAMES):
        stack = sample_motorcycle(seed=f)["stereo"]  # (N, 2, 3, H, W) in [0, 1]
        images = (stack.permute(0, 1, 3, 4, 2).numpy() * 255).round().astype(np.uint8)
        for view, name in enumerate(("left", "right")):
            (root / f"frame{f:03d}" / name).mkdir(parents=True)
            for k in range(images.shape[0]):
                skio.imsave(root / f"frame{f:03d}" / name / f"{k}.png", images[k, view], check_contrast=False)
        pairs.append(images)
    return root, pairs


def opencv_parts(pairs):
    """SGBM (OpenCV's defaults as ``backend=sgbm_wls`` sets them) with the WLS filter on the left and the
    mirrored right view of every exposure, and Mertens on the left images, for every frame."""
    merge = cv2.createMergeMertens(1.0, 1.0, 1.0)
    for images in pairs:
        for left, right in zip(images[:, 0], images[:, 1], strict=True):
            gl, gr = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY), cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
            matcher = cv2.StereoSGBM_create(0, 96, 5, 8 * 25, 32 * 25, 1, 63, 10, 100, 2,
                                            cv2.STEREO_SGBM_MODE_SGBM_3WAY)
            right_matcher = cv2.ximgproc.createRightMatcher(matcher)
            wls = cv2.ximgproc.createDisparityWLSFilter(matcher)
            wls.setLambda(8000.0)
            wls.setSigmaColor(1.5)
            dl, dr = matcher.compute(gl, gr), right_matcher.compute(gr, gl)
            wls.filter(dl, gl, None, dr)
            mirrored = matcher.compute(np.ascontiguousarray(gr[:, ::-1]), np.ascontiguousarray(gl[:, ::-1]))
            wls.filter(mirrored, np.ascontiguousarray(gr[:, ::-1]), None, right_matcher.compute(
                np.ascontiguousarray(gl[:, ::-1]), np.ascontiguousarray(gr[:, ::-1])))
        merge.process([cv2.cvtColor(im, cv2.COLOR_RGB2BGR) for im in images[:, 0]])


# the apps' default, the same with its right views from its hint matcher, and the fast choice of the README
# (SGBM with the same classical fill, no network)
PIPELINES = {"default": [], "default_right_sgbm": ["backend.right_view=sgbm"],
             "sgbm_filled": ["backend=sgbm_filled", "fusion=learned"]}


@pytest.mark.parametrize("pipeline", list(PIPELINES))
def test_infer_on_a_sequence_frames_per_second(benchmark, interleaved, frames, tmp_path, pipeline):
    root, pairs = frames
    runs = itertools.count()

    def ours():  # every run in a folder of its own (a run does not write over another's results)
        run_dir = f"hydra.run.dir={tmp_path / f'run{next(runs)}'}"
        assert run_app("infer", [f"data.root={root}", run_dir, *PIPELINES[pipeline]]) == 0

    info = interleaved(benchmark, f"mestereo infer ({pipeline}), {FRAMES} frames 741x500 x3 vs OpenCV parts", ours,
                       lambda: opencv_parts(pairs), rounds=5, calls=1, warmup=1)
    info["frames_per_second"] = FRAMES / (info["ours_ms"] / 1e3)
    print(f"\nmestereo infer ({pipeline}) on {FRAMES} frames: {info['frames_per_second']:.2f} frames/s "
          f"({info['ours_ms'] / FRAMES:.0f} ms per frame; OpenCV's parts "
          f"{info['anchor_ms'] / FRAMES:.0f} ms per frame)")
