r"""The matching network (backend=du2cnn_guided, with and without hints) against OpenCV SGBM on the same
pairs, at the sample's full 741 x 500, in interleaved rounds: 3 exposures x (left view, mirrored right
view), what the confident fusion needs.

    OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=2 .venv/bin/python -m pytest benchmarks/test_backend_bench.py \
        --benchmark-only -s

Each round times SGBM, the network without hints and the network with SGBM's hints (which include
SGBM's own run) back to back; the ratio of each round is printed with its median and range over the
rounds, so a quiet or a busy moment moves both sides of a ratio alike. The architecture is
``conf/model/du2cnn_sharp.yaml`` (speed does not depend on the weights).
"""

from __future__ import annotations

import statistics
import time

import cv2
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from skimage import data

from mestereo.config import compose
from mestereo.stereo.sgbm import SGBMStereo

THREADS = 2
ROUNDS = 5


@pytest.fixture(scope="module")
def pairs() -> torch.Tensor:
    """``(6, 2, 3, 500, 741)``: the sample at EV -1, 0, +1, each as the left pair and the mirrored, swapped one."""
    left, right, _ = data.stereo_motorcycle()
    pair = torch.from_numpy(np.stack([left, right])).permute(0, 3, 1, 2).float() / 255
    stack = torch.stack([(pair * 2.0**ev).clamp(0, 1) for ev in (-1.0, 0.0, 1.0)])
    return torch.cat([stack, stack.flip(-1)[:, [1, 0]]])


def _network(hints: bool) -> torch.nn.Module:
    torch.manual_seed(0)
    net = instantiate(compose(["model=du2cnn_sharp"]).model.du2cnn).eval()
    net.hints = hints
    return net


def _seconds(fn, x) -> float:
    with torch.inference_mode():
        start = time.perf_counter()
        fn(x)
        return time.perf_counter() - start


def test_backend_vs_sgbm_interleaved(benchmark, pairs):
    torch.set_num_threads(THREADS)
    cv2.setNumThreads(THREADS)
    sgbm, plain, guided = SGBMStereo(), _network(False), _network(True)
    for fn in (sgbm, plain, guided):  # warm-up
        _seconds(fn, pairs[:1])
    ratios: dict[str, list[float]] = {"du2cnn_guided_no_hints": [], "du2cnn_guided": []}
    times: dict[str, list[float]] = {"sgbm": [], "du2cnn_guided_no_hints": [], "du2cnn_guided": []}
    for _ in range(ROUNDS):
        anchor = _seconds(sgbm, pairs)
        times["sgbm"].append(anchor)
        for name, net in (("du2cnn_guided_no_hints", plain), ("du2cnn_guided", guided)):
            seconds = _seconds(net, pairs)
            times[name].append(seconds)
            ratios[name].append(seconds / anchor)
    benchmark.extra_info["rounds"] = ROUNDS
    for name, values in times.items():
        benchmark.extra_info[f"{name}_median_s"] = round(statistics.median(values), 3)
    print(f"\n[{THREADS}-thread CPU, 6 pairs of 741x500] SGBM median {statistics.median(times['sgbm']):.3f} s")
    for name, values in ratios.items():
        benchmark.extra_info[f"{name}_x_sgbm_median"] = round(statistics.median(values), 2)
        benchmark.extra_info[f"{name}_x_sgbm_range"] = [round(min(values), 2), round(max(values), 2)]
        print(f"{name}: median {statistics.median(times[name]):.3f} s, {statistics.median(values):.2f}x SGBM "
              f"(rounds {min(values):.2f}-{max(values):.2f}x)")
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)  # the figures are in extra_info
