import csv
import math

import cv2
import numpy as np
import pytest
from app_helpers import run_app
from skimage import data
from skimage import io as skio

from mestereo.data.pfm import read_pfm

EXPOSURES = 3


# The shipped network's fused EPE (px) on the demo's sample must stay below this bound (docs/training.md
# states it beside the measured value, 3.51 px).
NETWORK_EPE_BOUND = 5.0

SHIPPED = "as shipped"
NETWORK = "backend=du2cnn"

VARIANTS = [SHIPPED, "backend=sgbm", "backend=sgbm fusion=fixed", NETWORK]


@pytest.fixture(scope="module", params=VARIANTS)
def demo(request, tmp_path_factory):
    """``mestereo demo`` as shipped (the guided network with SGBM's hints, the learned fusion), with plain SGBM, with
    SGBM and the paper's fusion, and with the compact Du2CNN."""
    out = tmp_path_factory.mktemp("demo")
    extra = [] if request.param == SHIPPED else request.param.split()
    run = run_app("demo", *extra, f"hydra.run.dir={out}")
    assert run.code == 0, run.err
    return out, run, request.param


def table(out):
    with (out / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    return {row["method"]: {k: float(v) for k, v in row.items() if k != "method"} for row in rows}


@pytest.mark.slow
def test_demo_writes_every_file_and_says_where(demo):
    out, run, variant = demo
    for k in range(1, EXPOSURES + 1):
        for kind in ("disparity", "weight"):
            image = skio.imread(out / f"exp{k}_{kind}.png")
            assert image.shape == (500, 741, 3) and image.dtype == np.uint8
    for name in ("fused_disparity.png", "fused_image.png", "gt_disparity.png"):
        assert skio.imread(out / name).shape == (500, 741, 3)
    assert skio.imread(out / "overview.png").ndim == 3
    assert read_pfm(out / "fused_disparity.pfm").shape == (500, 741)
    assert read_pfm(out / "fused_confidence.pfm").shape == (500, 741)
    # the sample's times are 2^EV: the left view's radiance map, as OpenCV reads it, and its preview
    radiance = cv2.imread(str(out / "fused_radiance.hdr"), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_COLOR)
    assert radiance.shape == (500, 741, 3) and radiance.dtype == np.float32 and (radiance > 0).mean() > 0.99
    assert skio.imread(out / "fused_radiance.png").shape == (500, 741, 3)
    lines = [line for line in (out / "table.md").read_text().splitlines() if line.startswith("|")]
    assert len(lines) == 2 + EXPOSURES + 1  # header, separator, exposures, fused
    assert f"wrote {out}" in run.out
    title = {SHIPPED: "backend=du2cnn_guided, fusion=learned_du2cnn_guided",
             "backend=sgbm": "backend=sgbm, fusion=learned_du2cnn_guided",
             "backend=sgbm fusion=fixed": "backend=sgbm, fusion=fixed",
             NETWORK: "backend=du2cnn, fusion=learned_du2cnn_guided"}[variant]
    assert "| fused |" in run.out and f"Motorcycle: {title}" in run.out


@pytest.mark.slow
def test_demo_table_matches_the_written_map_and_the_shipped_ground_truth(demo):
    out, _, _ = demo
    fused = read_pfm(out / "fused_disparity.pfm")
    gt = data.stereo_motorcycle()[2]
    known = np.isfinite(gt)
    predicted = known & np.isfinite(fused)
    error = np.abs(fused - np.where(known, gt, 0.0))  # holes are stored as inf in the PFM
    row = table(out)["fused"]
    assert row["disp_epe"] == pytest.approx(error[predicted].mean(), rel=1e-4)
    assert row["disp_bad2"] == pytest.approx(((error > 2) | ~np.isfinite(fused))[known].mean(), rel=1e-4)
    assert row["disp_density"] == pytest.approx(predicted.sum() / known.sum(), rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("demo", VARIANTS[:3], indirect=True)
def test_fused_beats_every_single_exposure_on_bad2(demo):
    """As shipped and with SGBM, holes counted as bad, for the paper's fusion and the learned one."""
    out, run, _ = demo
    rows = table(out)
    exposures = [v for k, v in rows.items() if k != "fused"]
    assert len(exposures) == EXPOSURES
    assert all(math.isfinite(v) for row in rows.values() for v in row.values())
    assert all(rows["fused"]["disp_bad2"] < e["disp_bad2"] for e in exposures), rows
    assert "beats every single exposure" in run.out


@pytest.mark.slow
@pytest.mark.parametrize("demo", [NETWORK], indirect=True)
def test_the_shipped_networks_fused_epe_is_within_the_bound(demo):
    out, _, _ = demo
    rows = table(out)
    assert rows["fused"]["disp_density"] == 1.0  # a network leaves no holes
    assert math.isfinite(rows["fused"]["disp_epe"]) and rows["fused"]["disp_epe"] < NETWORK_EPE_BOUND, rows


def test_demo_takes_overrides(middlebury, tmp_path):
    run = run_app("demo", "backend=sgbm", "data=middlebury2014", f"data.root={middlebury}", "demo.scene=1",
                  "fusion=no_pyramid", f"hydra.run.dir={tmp_path}")
    assert run.code == 0, run.err
    assert "Beta: backend=sgbm, fusion=no_pyramid" in run.out
    assert read_pfm(tmp_path / "fused_disparity.pfm").shape == (125 - 8, 185 - 24)
    confidence = read_pfm(tmp_path / "fused_confidence.pfm")
    assert confidence.shape == (125 - 8, 185 - 24) and ((confidence >= 0) & (confidence <= 1)).all()
    assert skio.imread(tmp_path / "fused_confidence.png").shape == (125 - 8, 185 - 24, 3)
    assert len(table(tmp_path)) == EXPOSURES + 1
