"""Benchmarks run with 2 threads; each group holds our implementation and its anchor, and the
session ends with a table of ratios (ours / anchor, on the minimum time).

Rows timed with the ``interleaved`` fixture alternate ours and the anchor round by round (so a load
that comes and goes on a shared machine hits both), and report the median ratio over the rounds
with its spread (min–max); CUDA timings synchronise the device around each call."""

import os
import statistics
import time

import cv2
import pytest
import torch

THREADS = int(os.environ.get("MESTEREO_BENCH_THREADS", "2"))
# "wall" (default) or "cpu": the process's CPU time, which a shared machine's load disturbs less
# (with one thread it is the time the work itself took); CUDA rows always use the wall clock
CLOCK = os.environ.get("MESTEREO_BENCH_CLOCK", "wall")
torch.set_num_threads(THREADS)
cv2.setNumThreads(THREADS)
os.environ.setdefault("OMP_NUM_THREADS", str(THREADS))


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    session = getattr(config, "_benchmarksession", None)
    if session is None or not session.benchmarks:
        return
    _interleaved_summary(terminalreporter, session)
    groups: dict[str, dict[str, float]] = {}
    for bench in session.benchmarks:
        role = bench.extra_info.get("role")
        if role and bench.stats is not None:
            groups.setdefault(bench.group or bench.name, {})[role] = bench.stats.min
    rows = [(g, r) for g, r in sorted(groups.items()) if "anchor" in r]
    if not rows:
        return
    terminalreporter.write_sep("-", f"ratios to the anchor (min time, {THREADS} threads)")
    for group, roles in rows:
        anchor = roles["anchor"]
        for role, t in sorted(roles.items()):
            if role != "anchor":
                terminalreporter.write_line(
                    f"{group:40s} {role:22s} {t * 1e3:9.2f} ms  anchor {anchor * 1e3:9.2f} ms  ratio {t / anchor:6.2f}x"
                )


@pytest.fixture
def run_as():
    """``run_as(benchmark, role, fn, *args)``: time ``fn`` under inference mode, tagged with its role."""

    def run(benchmark, role, fn, *args):
        benchmark.extra_info["role"] = role

        def call():
            with torch.inference_mode():
                return fn(*args)

        return benchmark.pedantic(call, rounds=20, iterations=1, warmup_rounds=3)

    return run


def _interleaved_summary(terminalreporter, session):
    rows = [b for b in session.benchmarks if "ratio_median" in b.extra_info]
    if not rows:
        return
    terminalreporter.write_sep(
        "-", f"interleaved ratios to the anchor ({THREADS} threads, {CLOCK} clock; median of rounds, spread min-max)"
    )
    for bench in rows:
        e = bench.extra_info
        terminalreporter.write_line(
            f"{e['row']:58s} {e['ours_ms']:8.2f} ms  anchor {e['anchor_ms']:8.2f} ms  "
            f"ratio {e['ratio_median']:5.2f}x  ({e['ratio_min']:.2f}-{e['ratio_max']:.2f}, {e['rounds']} rounds)"
        )


def _timer(device: str):
    clock = time.process_time if CLOCK == "cpu" and device != "cuda" else time.perf_counter

    def timed(fn):
        if device == "cuda":
            torch.cuda.synchronize()
        start = clock()
        fn()
        if device == "cuda":
            torch.cuda.synchronize()
        return clock() - start

    return timed


@pytest.fixture
def interleaved():
    """``interleaved(benchmark, row, ours, anchor, device="cpu", rounds=7, calls=3)``: time ``ours`` and
    ``anchor`` (zero-argument callables) alternately over ``rounds`` rounds, the minimum of ``calls``
    calls each per round, under inference mode; store ours, the anchor and the ratio (median over the
    rounds, with min and max) in ``benchmark.extra_info``. ``ours`` runs on ``device``; the anchor is
    OpenCV on the CPU."""

    def run(benchmark, row, ours, anchor, device="cpu", rounds=7, calls=3, warmup=2):
        timed_ours, timed_anchor = _timer(device), _timer("cpu")
        ours_t, anchor_t = [], []

        def measure():
            with torch.inference_mode():
                for _ in range(warmup):
                    ours()
                    anchor()
                for r in range(rounds):
                    pair = [(timed_ours, ours, ours_t), (timed_anchor, anchor, anchor_t)]
                    for timer, fn, out in pair if r % 2 == 0 else pair[::-1]:
                        out.append(min(timer(fn) for _ in range(calls)))

        benchmark.pedantic(measure, rounds=1, iterations=1)
        ratios = [a / b for a, b in zip(ours_t, anchor_t)]
        benchmark.extra_info.update(
            row=row,
            device=device,
            rounds=rounds,
            ours_ms=statistics.median(ours_t) * 1e3,
            anchor_ms=statistics.median(anchor_t) * 1e3,
            ratio_median=statistics.median(ratios),
            ratio_min=min(ratios),
            ratio_max=max(ratios),
        )
        return benchmark.extra_info

    return run

