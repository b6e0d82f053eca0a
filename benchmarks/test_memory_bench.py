"""Peak memory of ``mestereo infer`` on a 1000 x 1500 stack of three exposures, whole and in tiles.

Each case runs the real command in a child process, which reports its resident memory after the
imports and its peak (``ru_maxrss``) at the end; the growth is what the run itself needed. The
figures are printed and kept in the benchmark's ``extra_info`` (``peak_gb``, ``growth_gb``); the
per-pixel constants of :data:`mestereo.apps.tiling.BYTES_PER_PIXEL` come from the untiled runs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image
from skimage import data

HEIGHT, WIDTH, EVS = 1000, 1500, (-1.0, 0.0, 1.0)

CHILD = """
import json, resource, sys
from mestereo.apps import cli
page = __import__("os").sysconf("SC_PAGE_SIZE")
start = int(open("/proc/self/statm").read().split()[1]) * page
code = cli.main(sys.argv[1:])
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print("MEMORY " + json.dumps({"code": code, "start": start, "peak": peak}))
"""


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """The sample pair resized to 1000 x 1500, three exposures, in the StereoFolder layout."""
    root = tmp_path_factory.mktemp("large")
    left, right, _ = data.stereo_motorcycle()
    for view, image in (("left", left), ("right", right)):
        (root / view).mkdir()
        big = np.asarray(Image.fromarray(image).resize((WIDTH, HEIGHT), Image.BICUBIC), dtype=np.float64)
        for k, ev in enumerate(EVS):
            exposed = np.clip(np.round(big * 2.0**ev), 0, 255).astype(np.uint8)
            Image.fromarray(exposed).save(root / view / f"{k}_ev{ev:+g}.png")
    return root


def measure(capture, out, backend: str, tiled: bool) -> dict[str, float]:
    limit = ["infer.max_megapixels=0.5", "infer.tile=true"] if tiled else ["infer.max_megapixels=null"]
    args = ["infer", f"backend={backend}", f"data.root={capture}", f"hydra.run.dir={out}", *limit]
    env = {**os.environ, "OMP_NUM_THREADS": "2"}
    done = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True, env=env, timeout=1800)
    line = next(x for x in done.stdout.splitlines() if x.startswith("MEMORY "))
    result = json.loads(line[len("MEMORY "):])
    assert result["code"] == 0, done.stderr[-3000:]
    return {"peak_gb": result["peak"] / 1e9, "growth_gb": (result["peak"] - result["start"]) / 1e9}


@pytest.mark.parametrize("tiled", [False, True], ids=["whole", "tiled"])
@pytest.mark.parametrize("backend", ["du2cnn", "du2cnn_guided", "sgbm"])
def test_infer_peak_memory(benchmark, capsys, capture, tmp_path, backend, tiled):
    figures = {}

    def run():
        figures.update(measure(capture, tmp_path / "out", backend, tiled))

    benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update(figures)
    per_pixel = figures["peak_gb"] * 1e9 / (HEIGHT * WIDTH * len(EVS))
    how = "tiled (0.5 Mpx windows)" if tiled else "whole"
    with capsys.disabled():
        print(f"\nmestereo infer {WIDTH}x{HEIGHT}x{len(EVS)} backend={backend} {how}: "
              f"peak {figures['peak_gb']:.2f} GB, growth {figures['growth_gb']:.2f} GB "
              f"({per_pixel:.0f} B per pixel and exposure)")
    assert figures["peak_gb"] > 0
