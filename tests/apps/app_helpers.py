"""Helpers of the app tests: small inputs in the exact on-disk formats, and running an app in-process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
from helpers import Run, run_app  # noqa: F401  (the app tests import them from here)
from skimage import data
from skimage import io as skio

from mestereo.data.pfm import write_pfm

# The shipped Motorcycle pair is a quarter of Motorcycle-perfect; these are its quarter-size
# calibration values (focal and doffs scaled by 1/4, baseline in mm unchanged).
QUARTER_FOCAL, QUARTER_DOFFS, BASELINE = 3979.911 / 4, 124.343 / 4, 193.001
SHRINK = 4  # the tiny scenes are the shipped pair shrunk 4x more: 185 x 125


def command_environment() -> dict[str, str]:
    """The environment of a child ``mestereo``: one thread, no inherited distributed settings."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    env.pop("WORLD_SIZE", None)
    return env


def start_command(*args: str, cwd: str | Path | None = None) -> subprocess.Popen:
    """``mestereo <args>`` started as a child process (to signal it, or to run two at once)."""
    command = [sys.executable, "-m", "mestereo.apps.cli", *args]
    # as from a terminal: Ctrl-C acts (a test runner's worker may ignore SIGINT, and children inherit that)
    return subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=command_environment(),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def run_command(*args: str, cwd: str | Path | None = None, timeout: float = 300) -> Run:
    """``mestereo <args>`` as a child process, to its end: its exit status, stdout and stderr."""
    return finish(start_command(*args, cwd=cwd), timeout)


def finish(process: subprocess.Popen, timeout: float = 300) -> Run:
    """Wait for a :func:`start_command` process: its exit status, stdout and stderr."""
    out, err = process.communicate(timeout=timeout)
    return Run(process.returncode, out, err)


def assert_user_error(run, *words: object) -> str:
    """The rule for bad input: exit status 2, no traceback, and exactly one error line on stderr
    (``mestereo <app>: error: ...``) that holds every one of ``words``. ``run``: anything with ``code``,
    ``out`` and ``err`` (an in-process or a child run). Returns that line."""
    assert run.code == 2, (run.code, run.out[-2000:], run.err[-4000:])
    assert "Traceback" not in run.err, run.err
    lines = [line for line in run.err.splitlines() if " error: " in line]
    assert len(lines) == 1 and lines[0].startswith("mestereo"), run.err
    for word in words:
        assert str(word) in lines[0], (word, lines[0])
    return lines[0]


def tiny_motorcycle() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shipped pair and ground truth shrunk 4x: uint8 left, right ``(125, 185, 3)`` and float32
    disparity ``(125, 185)`` with ``inf`` unknown (block centres, in the small image's pixels)."""
    left, right, disparity = data.stereo_motorcycle()
    h, w = (left.shape[0] // SHRINK) * SHRINK, (left.shape[1] // SHRINK) * SHRINK

    def shrink(image: np.ndarray) -> np.ndarray:
        blocks = image[:h, :w].astype(np.float64).reshape(h // SHRINK, SHRINK, w // SHRINK, SHRINK, -1)
        return np.round(blocks.mean(axis=(1, 3))).astype(np.uint8)

    d = disparity[SHRINK // 2 : h : SHRINK, SHRINK // 2 : w : SHRINK] / SHRINK
    return shrink(left), shrink(right), d.astype(np.float32)


def calib_text(width: int, height: int, cx_shift: float = 0.0) -> str:
    f, doffs = QUARTER_FOCAL / SHRINK, QUARTER_DOFFS / SHRINK
    cx, cy = 1244.772 / 16 - cx_shift, 1019.507 / 16
    return (f"cam0=[{f} 0 {cx}; 0 {f} {cy}; 0 0 1]\ncam1=[{f} 0 {cx + doffs}; 0 {f} {cy}; 0 0 1]\n"
            f"doffs={doffs}\nbaseline={BASELINE}\nwidth={width}\nheight={height}\nndisp=20\n")


def write_middlebury_scene(folder: Path, crop_x: int = 0, crop_y: int = 0) -> Path:
    """A Middlebury 2014 scene folder (im0.png, im1.png, disp0.pfm, calib.txt) from the tiny pair."""
    left, right, disparity = tiny_motorcycle()
    left, right, disparity = (a[crop_y:, crop_x:] for a in (left, right, disparity))
    folder.mkdir(parents=True)
    skio.imsave(folder / "im0.png", left, check_contrast=False)
    skio.imsave(folder / "im1.png", right, check_contrast=False)
    write_pfm(folder / "disp0.pfm", np.ascontiguousarray(disparity))
    (folder / "calib.txt").write_text(calib_text(left.shape[1], left.shape[0], cx_shift=crop_x))
    return folder


def write_exposure_folder(folder: Path, evs=(-1.0, 0.0, 1.0), calib: bool = True) -> Path:
    """A StereoFolder scene: left/ and right/ with one 8-bit image per exposure, and calib.txt."""
    left, right, _ = tiny_motorcycle()
    for view, image in (("left", left), ("right", right)):
        (folder / view).mkdir(parents=True)
        for k, ev in enumerate(evs):
            exposed = np.clip(np.round(image * 2.0**ev), 0, 255).astype(np.uint8)
            skio.imsave(folder / view / f"{k}_ev{ev:+g}.png", exposed, check_contrast=False)
    if calib:
        (folder / "calib.txt").write_text(calib_text(left.shape[1], left.shape[0]))
    return folder
