r"""Speed and size of the Du2CNN configurations on the CPU, next to OpenCV SGBM and this machine's fp32 matmul
rate, all measured in the same run (Middlebury third size, 370 x 450, the motorcycle pair at three exposures).

    OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=2 .venv/bin/python -m pytest benchmarks/test_models_bench.py \
        --benchmark-only -s --benchmark-columns=min,median,rounds

(``OMP_WAIT_POLICY=PASSIVE``: on a machine shared with other jobs, OpenMP threads that spin while
waiting make a two-thread forward several times slower; passive waiting keeps the figures meaningful.)

Every model figure is quoted against its anchors (x SGBM time; achieved GFLOP/s as a fraction of the
matmul rate), timed at the start of the run and again right beside each model (the best time of the
run counts), in ``extra_info`` and in a printed line; ratios use minimum times (the least disturbed by
other load). FLOPs are counted by
``torch.utils.flop_counter`` (convolutions and matrix products; one multiply-add = 2 FLOPs).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from skimage import data
from torch.utils.benchmark import Timer
from torch.utils.flop_counter import FlopCounterMode

from mestereo.config import compose
from mestereo.stereo.sgbm import SGBMStereo

THREADS = 2
HEIGHT, WIDTH = 370, 450
MATMUL_N = 2048
CONFIGS = ("du2cnn_compact", "du2cnn_paper")
ROUNDS = {"du2cnn_compact": 30, "du2cnn_paper": 3}
# RTX 2080 (the paper's GPU): 2944 CUDA cores x 1.71 GHz boost x 2 FLOPs.
RTX_2080_FP32_TFLOPS = 10.07
# name -> {"seconds": min time, ...}: the anchors, filled first (file order), then each model figure.
RESULTS: dict[str, dict[str, float]] = {}


@pytest.fixture(scope="module", autouse=True)
def _two_threads():
    previous = torch.get_num_threads()
    torch.set_num_threads(THREADS)
    cv2.setNumThreads(THREADS)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def stack() -> torch.Tensor:
    """``(1, 3, 2, 3, 370, 450)``: the motorcycle pair at a third of Middlebury full size, at -1, 0, +1 EV."""
    left, right, _ = data.stereo_motorcycle()
    views = [cv2.resize(v, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA) for v in (left, right)]
    pair = torch.from_numpy(np.stack(views)).permute(0, 3, 1, 2).float() / 255
    return torch.stack([(pair * 2.0**ev).clamp(0, 1) for ev in (-1.0, 0.0, 1.0)])[None]


@pytest.fixture(scope="module", params=CONFIGS)
def model(request):
    torch.manual_seed(0)
    return request.param, instantiate(compose([f"model={request.param}"]).model).eval()


def _run(benchmark, fn, rounds: int):
    with torch.inference_mode():
        benchmark.pedantic(fn, rounds=rounds, warmup_rounds=1, iterations=1)
    return benchmark.stats.stats.min


def _flops(fn) -> int:
    with torch.inference_mode(), FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


def _matmul():
    a, b = torch.randn(MATMUL_N, MATMUL_N), torch.randn(MATMUL_N, MATMUL_N)
    return lambda: torch.mm(a, b)


def _sgbm(stack: torch.Tensor, what: str):
    sgbm = SGBMStereo()  # the project's SGBM backend with its defaults (conf/backend/sgbm.yaml)
    batch = stack[0, 1:2] if what == "pair" else stack[0]  # the middle exposure, or all three
    return lambda: sgbm(batch)


def _anchor_again(key: str, fn) -> float:
    """Time an anchor once more, right beside a model, and keep its best time of the run.

    Other load on a shared machine comes and goes; an anchor timed only at the start of the run
    could be slowed (or not) very differently from the model timed a minute later.
    """
    with torch.inference_mode():
        measurement = Timer("fn()", globals={"fn": fn}, num_threads=THREADS).blocked_autorange(min_run_time=2.0)
    RESULTS[key]["seconds"] = min(RESULTS[key]["seconds"], min(measurement.times))
    return RESULTS[key]["seconds"]


def test_matmul_rate(benchmark):
    seconds = _run(benchmark, _matmul(), rounds=30)
    RESULTS["matmul"] = {"seconds": seconds}
    benchmark.extra_info["gflop_per_s"] = round(2 * MATMUL_N**3 / seconds / 1e9, 1)


@pytest.mark.parametrize("what", ["pair", "stack"])
def test_sgbm(benchmark, stack, what):
    _tag(benchmark, what, "anchor")
    RESULTS[f"sgbm_{what}"] = {"seconds": _run(benchmark, _sgbm(stack, what), rounds=30)}


def _tag(benchmark, what: str, role: str) -> None:
    """Group a model with its SGBM anchor for the ratio table of ``benchmarks/conftest.py``."""
    benchmark.group = f"du2cnn vs sgbm: {'one pair' if what == 'pair' else '3-exposure stack'} {HEIGHT}x{WIDTH}"
    benchmark.extra_info["role"] = role


def _record(benchmark, stack, key: str, seconds: float, flops: int, params: int, what: str) -> None:
    """Store a model's figures with its anchors in ``extra_info`` and print them as one line (``-s`` shows it)."""
    rate = flops / seconds / 1e9
    info = {"seconds": seconds, "gflop": flops / 1e9, "params_m": params / 1e6, "gflops_rate": rate}
    line = f"{key}: {params / 1e6:.2f} M params, {flops / 1e9:.1f} GFLOP, {seconds * 1e3:.1f} ms (min)"
    anchor = f"sgbm_{what}"
    if anchor in RESULTS:
        sgbm_seconds = _anchor_again(anchor, _sgbm(stack, what))
        info["x_sgbm"] = seconds / sgbm_seconds
        line += f", {info['x_sgbm']:.1f}x SGBM ({sgbm_seconds * 1e3:.1f} ms)"
    if "matmul" in RESULTS:
        matmul_rate = 2 * MATMUL_N**3 / _anchor_again("matmul", _matmul()) / 1e9
        info["fraction_of_matmul"] = rate / matmul_rate
        line += (f", {rate:.0f} GFLOP/s = {100 * info['fraction_of_matmul']:.0f}% of the fp32 matmul rate "
                 f"({matmul_rate:.0f} GFLOP/s)")
    RESULTS[key] = info
    benchmark.extra_info.update({k: round(v, 4) for k, v in info.items()})
    print(f"\n[{THREADS}-thread CPU, {HEIGHT}x{WIDTH}] {line}")


def test_du2cnn_pair(benchmark, stack, model):
    name, net = model
    pair = stack[:, 1]
    _tag(benchmark, "pair", name)
    flops = _flops(lambda: net.du2cnn(pair))
    seconds = _run(benchmark, lambda: net.du2cnn(pair), ROUNDS[name])
    _record(benchmark, stack, f"{name}_pair", seconds, flops, sum(p.numel() for p in net.du2cnn.parameters()), "pair")
    # What a GPU user should expect, from the FLOP count alone: an estimate, not a measurement.
    estimate_ms = flops / (0.5 * RTX_2080_FP32_TFLOPS * 1e12) * 1e3
    benchmark.extra_info["rtx2080_estimate_ms"] = round(estimate_ms, 1)
    print(f"estimate, not measured: {name} pair on an RTX 2080 at 50% of its fp32 peak: {estimate_ms:.0f} ms")


def test_mestereo_stack(benchmark, stack, model):
    name, net = model
    _tag(benchmark, "stack", name)
    flops = _flops(lambda: net(stack))
    seconds = _run(benchmark, lambda: net(stack), ROUNDS[name])
    _record(benchmark, stack, f"{name}_stack", seconds, flops, sum(p.numel() for p in net.parameters()), "stack")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU")
def test_mestereo_stack_cuda(benchmark, stack, model):
    """The same stack on the GPU (a copy of the model; CUDA-synchronised after each call)."""
    import copy

    name, net = model
    net = copy.deepcopy(net).cuda()
    x = stack.cuda()

    def call():
        with torch.inference_mode():
            net(x)
        torch.cuda.synchronize()

    benchmark.group = f"du2cnn on {torch.cuda.get_device_name()}: 3-exposure stack {HEIGHT}x{WIDTH}"
    benchmark.pedantic(call, rounds=ROUNDS[name], warmup_rounds=2, iterations=1)
    benchmark.extra_info["device"] = torch.cuda.get_device_name()
    print(f"\n[{torch.cuda.get_device_name()}, {HEIGHT}x{WIDTH}] {name} stack: "
          f"{benchmark.stats.stats.median * 1e3:.1f} ms (median of {ROUNDS[name]})")
