r"""The apps' learned backends, built as the apps build them (``conf/backend/du2cnn.yaml``,
``conf/backend/du2cnn_guided.yaml`` with and without hints), against OpenCV SGBM on the same pairs, at the
sample's full 741 x 500, in interleaved rounds: 3 exposures x (left view, mirrored right view), what the
confident fusion needs.

    OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=2 .venv/bin/python -m pytest benchmarks/test_backend_bench.py \
        --benchmark-only -s

Each round times SGBM and then every backend back to back; the ratio of each round is printed with its
median and range over the rounds, so a quiet or a busy moment moves both sides of a ratio alike. Wall
time and the process's CPU time (all its threads) are both reported: on a machine shared with other
jobs the CPU time moves far less than the wall time. The guided backend's time includes its own SGBM
run (the hints).

With a CUDA GPU (``torch.cuda.is_available()``) the CUDA rows run too: every backend on the GPU
(``torch.cuda.synchronize`` around each timed call; the hints' SGBM stays on the CPU) and the whole
pipeline per stack (``cfg.pipeline``: the apps' default, the guided network, and SGBM + WLS), at 741 x 500, at
1482 x 1000 and at Middlebury full size 2964 x 2000 (the sample upsampled: speed does not depend on
the content). Without a GPU they are skipped.
"""

from __future__ import annotations

import statistics
import time

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hydra.utils import instantiate
from skimage import data

from mestereo.config import compose
from mestereo.stereo.sgbm import SGBMStereo

THREADS = 2
ROUNDS = 5
BACKENDS = {
    "sgbm_wls": ["backend=sgbm_wls"],  # SGBM + OpenCV's left-right WLS filter
    "sgbm_filled": ["backend=sgbm_filled"],  # SGBM with the classical fill of its holes
    "du2cnn": ["backend=du2cnn"],
    "du2cnn_guided_no_hints": ["backend=du2cnn_guided", "backend.hints=false"],
    "du2cnn_guided": ["backend=du2cnn_guided"],  # the apps' default backend
    # the same, its right views from its hint matcher with the hole rule (the mirrored pairs go to SGBM)
    "du2cnn_guided_right_sgbm": ["backend=du2cnn_guided", "backend.right_view=sgbm"],
}
CUDA_SIZES = ((500, 741), (1000, 1482), (2000, 2964))


@pytest.fixture(scope="module")
def pairs() -> torch.Tensor:
    """``(6, 2, 3, 500, 741)``: the sample at EV -1, 0, +1, each as the left pair and the mirrored, swapped one."""
    left, right, _ = data.stereo_motorcycle()
    pair = torch.from_numpy(np.stack([left, right])).permute(0, 3, 1, 2).float() / 255
    stack = torch.stack([(pair * 2.0**ev).clamp(0, 1) for ev in (-1.0, 0.0, 1.0)])
    return torch.cat([stack, stack.flip(-1)[:, [1, 0]]])


def _backend(overrides: list[str], device: str = "cpu") -> torch.nn.Module:
    return instantiate(compose(overrides).backend).to(device).eval()


def _both_views(net: torch.nn.Module):
    """What the pipeline runs on the pairs (the left ones first, then the mirrored ones): all through the backend,
    or the mirrored half through its ``right_matcher`` when it names one."""
    right = getattr(net, "right_matcher", None)
    if right is None:
        return net
    return lambda x: (net(x[: len(x) // 2]), right(x[len(x) // 2:]))


def _seconds(fn, x, sync: bool = False) -> tuple[float, float]:
    """Wall and process-CPU seconds of one call under inference mode (CUDA-synchronised when ``sync``)."""
    with torch.inference_mode():
        if sync:
            torch.cuda.synchronize()
        cpu, start = time.process_time(), time.perf_counter()
        fn(x)
        if sync:
            torch.cuda.synchronize()
        return time.perf_counter() - start, time.process_time() - cpu


def _spread(values: list[float]) -> str:
    return f"median {statistics.median(values):.2f} (rounds {min(values):.2f}-{max(values):.2f})"


def test_backend_vs_sgbm_interleaved(benchmark, pairs):
    torch.set_num_threads(THREADS)
    cv2.setNumThreads(THREADS)
    sgbm = SGBMStereo()
    nets = {name: _both_views(_backend(overrides)) for name, overrides in BACKENDS.items()}
    for fn in (sgbm, *nets.values()):  # warm-up: one left pair and its mirrored one
        _seconds(fn, pairs[[0, 3]])
    wall: dict[str, list[float]] = {name: [] for name in ("sgbm", *nets)}
    cpu: dict[str, list[float]] = {name: [] for name in ("sgbm", *nets)}
    for _ in range(ROUNDS):
        for name, fn in (("sgbm", sgbm), *nets.items()):
            w, c = _seconds(fn, pairs)
            wall[name].append(w)
            cpu[name].append(c)
    benchmark.extra_info["rounds"] = ROUNDS
    print(f"\n[{THREADS}-thread CPU, 6 pairs of 741x500, {ROUNDS} interleaved rounds] SGBM wall median "
          f"{statistics.median(wall['sgbm']) * 1e3:.0f} ms, CPU {statistics.median(cpu['sgbm']) * 1e3:.0f} ms")
    for name in nets:
        ratio_wall = [t / a for t, a in zip(wall[name], wall["sgbm"], strict=True)]
        ratio_cpu = [t / a for t, a in zip(cpu[name], cpu["sgbm"], strict=True)]
        benchmark.extra_info[f"{name}_median_ms"] = round(statistics.median(wall[name]) * 1e3)
        benchmark.extra_info[f"{name}_x_sgbm_median"] = round(statistics.median(ratio_wall), 2)
        benchmark.extra_info[f"{name}_x_sgbm_range"] = [round(min(ratio_wall), 2), round(max(ratio_wall), 2)]
        benchmark.extra_info[f"{name}_cpu_x_sgbm_median"] = round(statistics.median(ratio_cpu), 2)
        benchmark.extra_info[f"{name}_cpu_x_sgbm_range"] = [round(min(ratio_cpu), 2), round(max(ratio_cpu), 2)]
        print(f"{name}: wall {statistics.median(wall[name]) * 1e3:.0f} ms, x SGBM {_spread(ratio_wall)}; "
              f"CPU {statistics.median(cpu[name]) * 1e3:.0f} ms, x SGBM {_spread(ratio_cpu)}")
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)  # the figures are in extra_info


def _resized(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    if tuple(x.shape[-2:]) == size:
        return x
    lead = x.shape[:-3]
    flat = F.interpolate(x.flatten(0, -4), size=size, mode="bilinear", align_corners=False).clamp(0, 1)
    return flat.unflatten(0, lead)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU")
@pytest.mark.parametrize("size", CUDA_SIZES, ids=lambda s: f"{s[1]}x{s[0]}")
def test_backends_cuda(benchmark, pairs, size):
    device = "cuda"
    x = _resized(pairs, size).to(device)
    sgbm = SGBMStereo()
    nets = {name: _backend(overrides, device) for name, overrides in BACKENDS.items()}
    for fn in nets.values():  # warm-up: kernels, allocator, cuDNN's choices
        for _ in range(2):
            _seconds(fn, x, sync=True)
    times: dict[str, list[float]] = {name: [] for name in ("sgbm_cpu", *nets)}
    for _ in range(ROUNDS):
        times["sgbm_cpu"].append(_seconds(sgbm, x, sync=True)[0])
        for name, fn in nets.items():
            times[name].append(_seconds(fn, x, sync=True)[0])
    print(f"\n[{torch.cuda.get_device_name()}, 6 pairs of {size[1]}x{size[0]}, {ROUNDS} rounds]")
    for name, values in times.items():
        ratio = [t / a for t, a in zip(values, times["sgbm_cpu"], strict=True)]
        benchmark.extra_info[f"{name}_ms_median"] = round(statistics.median(values) * 1e3, 1)
        benchmark.extra_info[f"{name}_ms_range"] = [round(min(values) * 1e3, 1), round(max(values) * 1e3, 1)]
        print(f"{name}: {statistics.median(values) * 1e3:.1f} ms (rounds {min(values) * 1e3:.1f}-"
              f"{max(values) * 1e3:.1f}), x SGBM on the CPU {_spread(ratio)}")
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU")
@pytest.mark.parametrize("size", CUDA_SIZES, ids=lambda s: f"{s[1]}x{s[0]}")
def test_pipeline_per_stack_cuda(benchmark, pairs, size):
    """The whole pipeline (``cfg.pipeline``: backend, right views when the fusion needs them, fusion) per
    3-exposure stack on the GPU: the apps' default (the guided network) and SGBM + WLS."""
    stack = _resized(pairs[:3], size)[None].to("cuda")  # (1, 3, 2, 3, H, W): the three left pairs
    pipelines = {"default": [], "sgbm_wls": ["backend=sgbm_wls"]}
    built = {name: instantiate(compose(o).pipeline).to("cuda").eval() for name, o in pipelines.items()}
    for fn in built.values():
        for _ in range(2):
            _seconds(fn, stack, sync=True)
    times: dict[str, list[float]] = {name: [] for name in built}
    for _ in range(ROUNDS):
        for name, fn in built.items():
            times[name].append(_seconds(fn, stack, sync=True)[0])
    print(f"\n[{torch.cuda.get_device_name()}, one stack of 3 exposures, {size[1]}x{size[0]}, {ROUNDS} rounds]")
    for name, values in times.items():
        benchmark.extra_info[f"{name}_ms_per_stack_median"] = round(statistics.median(values) * 1e3, 1)
        benchmark.extra_info[f"{name}_ms_per_stack_range"] = [round(min(values) * 1e3, 1), round(max(values) * 1e3, 1)]
        print(f"pipeline {name}: {statistics.median(values) * 1e3:.1f} ms per stack "
              f"(rounds {min(values) * 1e3:.1f}-{max(values) * 1e3:.1f})")
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)


@pytest.mark.parametrize("name", ["du2cnn", "du2cnn_guided"])
def test_profile_backend(benchmark, pairs, name):
    """Where a backend's time goes: ``torch.profiler`` on one call on the 6 pairs (after a warm-up call),
    the operators sorted by self CPU time (OpenCV's SGBM, the hints, is not an ATen operator)."""
    from torch.profiler import ProfilerActivity, profile

    torch.set_num_threads(THREADS)
    cv2.setNumThreads(THREADS)
    net = _backend(BACKENDS[name])
    _seconds(net, pairs)
    with torch.inference_mode(), profile(activities=[ProfilerActivity.CPU]) as prof:
        net(pairs)
    table = prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=15)
    print(f"\n[{THREADS}-thread CPU, {name}, 6 pairs of 741x500]\n{table}")
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
