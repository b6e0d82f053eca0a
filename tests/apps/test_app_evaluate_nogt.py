"""mestereo evaluate without ground truth: tiny OAK-D pairs (stereodemo layout), scored by agreement with SGBM."""

import json

import numpy as np
import pytest
from app_helpers import assert_user_error, run_app, tiny_motorcycle
from skimage import io as skio

from mestereo.data import OakDPairs
from mestereo.evaluation.tables import AGREEMENT_COLUMNS, read_csv
from mestereo.metrics import lr_consistent
from mestereo.stereo import SGBMStereo

CALIBRATION = {"width": 640, "height": 480, "baseline_meters": 0.075, "fx": 451.0344543457031,
               "fy": 451.0344543457031, "cx0": 299.03839111328125, "cx1": 299.03839111328125,
               "cy": 255.16502380371094, "depth_range": [1.0, 5.0],
               "left_image_rect_normalized": [0, 0.0417, 0.9547, 1]}


@pytest.fixture(scope="module")
def oakd(tmp_path_factory):
    """Two grey pairs in the stereodemo OAK-D layout: the tiny Motorcycle and a crop of it (160 x 120, 4:3)."""
    root = tmp_path_factory.mktemp("oak-d")
    left, right, _ = tiny_motorcycle()
    grey = lambda rgb: np.round(rgb @ [0.299, 0.587, 0.114]).astype(np.uint8)  # noqa: E731
    for name, (x, y) in (("bike", (0, 0)), ("crop", (20, 4))):
        skio.imsave(root / f"{name}_left.png", grey(left)[y : y + 120, x : x + 160], check_contrast=False)
        skio.imsave(root / f"{name}_right.png", grey(right)[y : y + 120, x : x + 160], check_contrast=False)
    (root / "stereodemo_calibration.json").write_text(json.dumps(CALIBRATION, indent=4))
    return root


@pytest.fixture(scope="module")
def agreed(oakd, tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluate-oakd")
    run = run_app("evaluate", "data=oakd", f"data.root={oakd}", "backend=sgbm", f"hydra.run.dir={out}")
    assert run.code == 0, run.err
    return out, run


def test_sgbm_agrees_with_itself_on_its_consistent_pixels(agreed, oakd):
    out, _ = agreed
    rows = read_csv(out / "agreement.csv")
    assert list(rows[0]) == list(AGREEMENT_COLUMNS) and [r["scene"] for r in rows] == ["bike", "crop"]
    pairs = OakDPairs(oakd)
    for i, r in enumerate(rows):
        assert float(r["agree2"]) == 1.0  # one exposure: the fusion returns SGBM's map itself
        views = SGBMStereo().match(pairs[i]["stereo"])
        consistent = lr_consistent(views["disparity"], views["disparity_right"])
        assert float(r["sgbm_density"]) == pytest.approx(consistent.float().mean().item())
        assert 0.3 < float(r["sgbm_density"]) < float(r["fused_density"]) <= 1
    assert not (out / "scenes.csv").exists() and not (out / "summary.csv").exists()


def test_summary_has_every_pair_the_mean_and_the_worst(agreed):
    out, run = agreed
    markdown = (out / "summary.md").read_text()
    rows = {r["scene"]: r for r in read_csv(out / "agreement.csv")}
    lines = {line.split(" | ")[0][2:]: line for line in markdown.splitlines() if line.startswith("| ")}
    assert {"bike", "crop", "**mean**"} <= set(lines)
    density = np.mean([float(r["sgbm_density"]) for r in rows.values()])
    assert f"| {density:.3f} |" in lines["**mean**"]
    worst = min(rows.values(), key=lambda r: float(r["agree2"]))["scene"]
    assert f"**worst: {worst}**" in lines
    assert markdown.strip() in run.out


def test_pictures_of_every_pair(agreed):
    out, _ = agreed
    for folder in ("001-bike", "002-crop"):
        for name in ("left", "sgbm_disparity", "fused_disparity", "disagreement"):
            assert skio.imread(out / "scenes" / folder / f"{name}.png").shape == (120, 160, 3)
        disagreement = skio.imread(out / "scenes" / folder / "disagreement.png")
        dark_blue = np.array([0.19, 0.07, 0.23]) * 255  # |difference| = 0 on every consistent pixel
        lit = disagreement.any(axis=-1)
        assert lit.mean() > 0.3 and np.abs(disagreement[lit] - dark_blue).max() <= 1


def test_another_backend_measures_below_one(oakd, tmp_path):
    run = run_app("evaluate", "data=oakd", f"data.root={oakd}", "backend=sgbm", "backend.wls=true",
                  "fusion=fixed", "evaluate.pictures=false", "evaluate.limit=1", f"hydra.run.dir={tmp_path}")
    assert run.code == 0, run.err
    row = read_csv(tmp_path / "agreement.csv")[0]
    assert 0.5 < float(row["agree2"]) < 1 and float(row["fused_density"]) > 0.99  # WLS: (nearly) dense


def test_no_reference_no_score(oakd, tmp_path):
    run = run_app("evaluate", "data=oakd", f"data.root={oakd}", "backend=sgbm", "evaluate.reference=null",
                  f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "no ground-truth disparity")
    missing = run_app("evaluate", "data=oakd", f"hydra.run.dir={tmp_path}")
    assert_user_error(missing, "data=oakd needs data.root")
    other = run_app("evaluate", "data=oakd", f"data.root={oakd}", "evaluate.reference=bm", f"hydra.run.dir={tmp_path}")
    assert_user_error(other, "evaluate.reference=bm")


def test_left_image_is_the_pair_itself(agreed, oakd):
    out, _ = agreed
    written = skio.imread(out / "scenes" / "001-bike" / "left.png")
    expected = skio.imread(oakd / "bike_left.png")
    assert all(np.array_equal(written[..., c], expected) for c in range(3))


def test_a_multirun_without_ground_truth_gives_one_agreement_table(oakd, tmp_path):
    sweep = tmp_path / "sweep"
    run = run_app("evaluate", "-m", "data=oakd", f"data.root={oakd}", "backend=sgbm", "backend.wls=false,true",
                  "fusion=fixed", "evaluate.pictures=false", f"hydra.sweep.dir={sweep}")
    assert run.code == 0, run.err
    assert "no finished mestereo evaluate job" not in run.err
    rows = read_csv(sweep / "agreement_comparison.csv")
    assert [(r["run"], r["scene"]) for r in rows] == [(f"backend.wls={w}", s) for w in ("False", "True")
                                                      for s in ("bike", "crop")]
    plain = [r for r in rows if r["run"] == "backend.wls=False"]
    assert all(float(r["agree2"]) == 1.0 for r in plain)  # SGBM agrees with itself on its consistent pixels
    table = (sweep / "agreement_comparison.md").read_text()
    assert "| backend.wls=False | 2 | 1.000 |" in table and f"wrote {sweep / 'agreement_comparison.md'}" in run.out
